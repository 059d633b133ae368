"""``python -m loki_exp.results.by_action RUN_DIR [--stage val]``: where a trained run wins or loses
against the constant-velocity / action-persistence reference, by each agent's last observed action.

A table's row (vehicle ADE, vehicle intention accuracy) sums agents whose futures are of different
kinds: a car waiting at a red light, one cruising, one turning. This splits a run's N = 1 figures
(z = 0) and the reference's on the same agents by agent type and last observed action (the class
persistence predicts), and gives each group's share of the type's gap to the reference, so that a
diagnosis can say which agents a change should help. Intention figures count the frames
:class:`~loki_exp.metrics.IntentionAccuracy` counts (every scored agent of the type); ADE figures the
agents of the type's ADE category (pedestrians; vehicles that move, the tables' ``vehicle`` row).
Where the model's intention departs from the last observed action, and how often it is right there,
says whether its heads foresee changes of action or only persist: a head that persists everywhere
matches persistence exactly, one that departs often and is right under half of those times loses.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import pandas as pd
import torch

from loki_exp.cli import add_out, add_set, print_table, run_command, run_parser
from loki_exp.data import schema
from loki_exp.data.batch import Forecast, SceneBatch, SceneSample
from loki_exp.evaluate import load_split
from loki_exp.metrics import sample_errors, scored_agents, scored_class_mask, scored_intention_frames
from loki_exp.models.base import ForecastModel
from loki_exp.models.cv import ConstantVelocity

#: Per agent type: (name, type code, intention vocabulary, None class, scored-class mask, ADE category).
TYPES = (
    ("vehicle", schema.VEHICLE, schema.VEHICLE_INTENTS, schema.VEHICLE_NONE,
     scored_class_mask(schema.NUM_VEHICLE_INTENTS, schema.VEHICLE_SCORED_INTENTS), "vehicle"),
    ("pedestrian", schema.PEDESTRIAN, schema.PEDESTRIAN_INTENTS, schema.PEDESTRIAN_NONE,
     scored_class_mask(schema.NUM_PEDESTRIAN_INTENTS, schema.PEDESTRIAN_SCORED_INTENTS), "pedestrian"),
)

#: Metres: an agent whose endpoint lies closer than this to its last observed position stays (the
#: windows' ``moving_min_distance``).
STAY_DISTANCE = 1.0


def intention_predictions(forecast: Forecast, batch: SceneBatch, code: int,
                          scored_class: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
    """(class, counted) [A, T] each of the forecast's first sample for agents of type ``code``
    (:func:`~loki_exp.metrics.scored_intention_frames`); None for a model without intention heads."""
    logits = forecast.vehicle_intent_logits if code == schema.VEHICLE else forecast.pedestrian_intent_logits
    if logits is None:
        return None
    return scored_intention_frames(logits[0], batch, code, scored_class)


def correct_intention_frames(forecast: Forecast, batch: SceneBatch, code: int,
                             scored_class: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
    """Per agent [A]: the frames of type ``code`` whose intention the forecast's first sample gets
    right, and the frames counted; None for a model without intention heads."""
    predicted = intention_predictions(forecast, batch, code, scored_class)
    if predicted is None:
        return None
    pred, frame = predicted
    return ((pred == batch.fut_intent) & frame).sum(1), frame.sum(1)


def along_last_step(displacement: torch.Tensor, batch: SceneBatch) -> torch.Tensor:
    """[A] signed length of each agent's ``displacement`` [A, 2] along its last observed step (0 for
    an agent that did not move): how far ahead an endpoint lies, so that a group whose forecasts
    overshoot (or fall short of) the truth's progress shows it apart from its sideways error."""
    step = batch.obs_vel[:, -1]
    heading = step / step.norm(dim=-1, keepdim=True).clamp_min(1e-12)  # 0 where the step is 0
    return (displacement * heading).sum(-1)


def endpoint_error_parts(end: torch.Tensor, batch: SceneBatch) -> tuple[torch.Tensor, torch.Tensor]:
    """[A] each, the distance of a forecast's endpoint ``end`` [A, 2] from the truth's along the
    agent's last observed step and across it (NaN where the last future frame is not annotated):
    whether a group's endpoint error is one of progress (speed: braking, queues, lights) or of
    direction (turns, lane changes)."""
    error = end - batch.fut_pos[:, -1]
    along = along_last_step(error, batch)
    across = (error.pow(2).sum(-1) - along.pow(2)).clamp_min(0.0).sqrt()
    known = batch.fut_valid[:, -1]
    nan = torch.full_like(along, float("nan"))
    return torch.where(known, along.abs(), nan), torch.where(known, across, nan)


def agent_rows(model: ForecastModel, reference: ForecastModel, samples: Sequence[SceneSample],
               collate: Callable[[list[SceneSample]], SceneBatch], batch_size: int,
               num_samples: int = 20) -> pd.DataFrame:
    """One row per scored agent: type, last observed action, whether its ADE is scored (its type's
    category), both N = 1 ADEs, both predictors' correct intention frames out of its frames, the
    frames where the model's class is not the reference's and how many of those it gets right,
    whether the truth, the model and the reference end within :data:`STAY_DISTANCE` of the start,
    and the share of the model's ``num_samples`` forecasts that do (a calibrated model's share
    matches the truth's rate in every group: the N = 1 forecast of a bimodal future, stay or go,
    can only be one of them, the samples should hold both)."""
    parts = []
    for start in range(0, len(samples), batch_size):
        batch = collate(list(samples[start:start + batch_size]))
        with torch.no_grad():
            forecasts = model.predict(batch, 1), reference.predict(batch, 1)
            sampled = model.predict(batch, num_samples).traj[:, :, -1]  # [N, A, 2] endpoints
        sampled_stay = ((sampled - batch.last_obs_pos).norm(dim=-1) < STAY_DISTANCE).float().mean(0)
        ades = [sample_errors(f.traj, batch.fut_pos, batch.fut_valid)[0][0] for f in forecasts]
        ends = [path[:, -1] - batch.last_obs_pos for path in (batch.fut_pos, *(f.traj[0] for f in forecasts))]
        travel = [end.norm(dim=-1) for end in ends]
        ahead = [along_last_step(end, batch) for end in ends]
        error_parts = [endpoint_error_parts(f.traj[0][:, -1], batch) for f in forecasts]
        for name, code, vocabulary, none, scored_class, category in TYPES:
            agents = scored_agents(batch) & (batch.agent_type == code)
            if not agents.any():
                continue
            observed = batch.obs_vehicle_action if code == schema.VEHICLE else batch.obs_pedestrian_action
            last = ConstantVelocity.persisted_action(observed, none)
            predicted = [intention_predictions(forecast, batch, code, scored_class) for forecast in forecasts]
            if predicted[0] is None:
                raise ValueError(f"{type(model).__name__} predicts no intentions: nothing to split by action")
            (model_class, frame), (reference_class, _) = predicted
            right = [(c == batch.fut_intent) & frame for c in (model_class, reference_class)]
            departs = (model_class != reference_class) & frame
            parts.append(pd.DataFrame({
                "type": name,
                "last_action": np.asarray(vocabulary)[last[agents].numpy()],
                "ade_scored": batch.category[agents, schema.CATEGORIES.index(category)].numpy(),
                "model_ade": ades[0][agents].numpy(), "reference_ade": ades[1][agents].numpy(),
                "model_correct": right[0].sum(1)[agents].numpy(), "reference_correct": right[1].sum(1)[agents].numpy(),
                "frames": frame.sum(1)[agents].numpy(),
                "model_departs": departs.sum(1)[agents].numpy(),
                "model_departs_right": (departs & right[0]).sum(1)[agents].numpy(),
                **{f"{who}_stays": (distance[agents] < STAY_DISTANCE).numpy()
                   for who, distance in zip(("truth", "model", "reference"), travel)},
                "model_samples_stay": sampled_stay[agents].numpy(),
                **{f"{who}_ahead": along[agents].numpy() for who, along in zip(("truth", "model", "reference"), ahead)},
                **{f"{who}_{part}_error": error[agents].numpy() for who, parts_of in zip(("model", "reference"), error_parts)
                   for part, error in zip(("along", "across"), parts_of)},
            }))
    return pd.concat(parts, ignore_index=True)


def summarise(rows: pd.DataFrame) -> pd.DataFrame:
    """Per (type, last action) and per type (``all``): intention accuracy of both, the group's
    share of the type's net frame difference, the share of frames where the model's class departs
    from the reference's and the model's accuracy on those; ADE of both over the ADE-scored agents, their ratio,
    and the group's share of the type's summed ADE difference; the fraction of agents that stay
    (truth, model, reference); and over the ADE-scored agents, how far ahead along the last observed
    step the endpoints lie on average (m; truth, model, reference) and the mean endpoint error along
    and across that step (m; model, reference; agents with an annotated last frame)."""
    out = []
    for name, typed in rows.groupby("type", sort=False):
        frame_gap = (typed["model_correct"] - typed["reference_correct"]).sum()
        scored = typed[typed["ade_scored"]]
        ade_gap = (scored["model_ade"] - scored["reference_ade"]).sum()
        groups = [(action, group) for action, group in typed.groupby("last_action", sort=True)] + [("all", typed)]
        for action, group in groups:
            frames, departures = group["frames"].sum(), group["model_departs"].sum()
            ade = group[group["ade_scored"]]
            out.append({
                "type": name, "last observed action": action, "agents": len(group), "frames": int(frames),
                "intent acc model": group["model_correct"].sum() / frames if frames else np.nan,
                "intent acc reference": group["reference_correct"].sum() / frames if frames else np.nan,
                "share of frame gap": (group["model_correct"] - group["reference_correct"]).sum() / frame_gap
                if frame_gap else np.nan,
                "departs from reference": group["model_departs"].sum() / frames if frames else np.nan,
                "right when departing": group["model_departs_right"].sum() / departures if departures else np.nan,
                "ADE agents": len(ade),
                "ADE model": ade["model_ade"].mean() if len(ade) else np.nan,
                "ADE reference": ade["reference_ade"].mean() if len(ade) else np.nan,
                "ADE ratio": ade["model_ade"].sum() / ade["reference_ade"].sum() if len(ade) else np.nan,
                "share of ADE gap": (ade["model_ade"] - ade["reference_ade"]).sum() / ade_gap if ade_gap else np.nan,
                **{f"stays {who}": group[f"{who}_stays"].mean() for who in ("truth", "model", "reference")},
                "stays model samples": group["model_samples_stay"].mean(),
                **{f"ahead {who}": ade[f"{who}_ahead"].mean() if len(ade) else np.nan
                   for who in ("truth", "model", "reference")},
                **{f"end error {part} {who}": ade[f"{who}_{part}_error"].mean() if len(ade) else np.nan
                   for part in ("along", "across") for who in ("model", "reference")},
            })
    return pd.DataFrame(out)


def by_action(run_dir: Path, stage: str = "test", which: str = "best", k_vehicle: int = 1,
              k_pedestrian: int = 5, num_samples: int = 20, heldout_seed: int = 1,
              overrides: Sequence[str] = ()) -> pd.DataFrame:
    """The table for ``run_dir``'s checkpoint on ``stage`` (:func:`~loki_exp.evaluate.load_split`,
    with ``overrides``) against ``ConstantVelocity(k_vehicle, k_pedestrian)``."""
    run, samples = load_split(run_dir, which, stage, heldout_seed, overrides)
    rows = agent_rows(run.system.model, ConstantVelocity(k_vehicle, k_pedestrian), samples,
                      run.datamodule.collate, run.datamodule.eval_batch_size, num_samples)
    return summarise(rows)


def main(argv: Sequence[str] | None = None) -> int:
    parser = run_parser("python -m loki_exp.results.by_action", __doc__)
    parser.add_argument("--k-vehicle", type=int, default=1, help="velocities averaged by the reference (vehicles)")
    parser.add_argument("--k-pedestrian", type=int, default=5, help="(pedestrians)")
    parser.add_argument("--samples", type=int, default=20, help="forecasts per agent for the 'stays model samples' column")
    args = add_out(add_set(parser)).parse_args(argv)

    def report() -> None:
        table = by_action(args.run_dir, args.stage, args.ckpt, args.k_vehicle, args.k_pedestrian, args.samples,
                          args.heldout_seed, args.overrides)
        print_table(table, args.out)

    return run_command(report)


if __name__ == "__main__":
    sys.exit(main())
