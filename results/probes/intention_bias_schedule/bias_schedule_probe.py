"""Does the persistence bias need to shrink with the forecast step?

``python results/probes/intention_bias_schedule/bias_schedule_probe.py RUN --stage val|heldout_traffic``

The LOKI heads' reported intention is argmax(logits + b * one_hot(last observed action)) outside
training (``persistence_bias``, docs/loki_model_choices.md, "Persistence bias"); b is one number for all 25 future steps. The
truth departs from the last observed action more often the further ahead a step lies, so a bias
that suits step 1 may hide every change the heads foresee at step 25. This decodes a run once with
both biases 0 (the trajectories are the same: the bias acts on the reported intentions only), keeps
the scored frames' logits, and scores, offline, accuracy and balanced accuracy (the metric's
definition: mean recall over the scored classes present) for a linear schedule
b(t) = b_first + (b_last - b_first) * t / (T - 1) over a grid, next to persistence.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from loki_exp.data import schema
from loki_exp.evaluate import load_split
from loki_exp.metrics import IntentionAccuracy, scored_class_mask, scored_intention_frames
from loki_exp.models.cv import ConstantVelocity

TYPES = {"vehicle": (schema.VEHICLE, schema.VEHICLE_NONE, schema.NUM_VEHICLE_INTENTS, schema.VEHICLE_SCORED_INTENTS),
         "pedestrian": (schema.PEDESTRIAN, schema.PEDESTRIAN_NONE, schema.NUM_PEDESTRIAN_INTENTS,
                        schema.PEDESTRIAN_SCORED_INTENTS)}
BIASES = (0.0, 2.0, 4.0, 8.0, 12.0, 16.0, 20.0, 24.0, 32.0)


def scored_frames(run_dir: Path, stage: str, overrides: list[str]) -> dict[str, dict[str, np.ndarray]]:
    """Per type: logits [F, C], last observed (persisted) action [F], truth [F], step [F] of every
    frame IntentionAccuracy counts, decoded at z = 0 with both persistence biases 0."""
    run, samples = load_split(run_dir, "best", stage, 1, [*overrides, "model.vehicle_persistence_bias=0",
                                                           "model.pedestrian_persistence_bias=0"])
    model, collate, size = run.system.model, run.datamodule.collate, run.datamodule.eval_batch_size
    model.eval()
    out: dict[str, dict[str, list]] = {name: {"logits": [], "last": [], "truth": [], "step": []} for name in TYPES}
    for start in range(0, len(samples), size):
        batch = collate(list(samples[start:start + size]))
        with torch.no_grad():
            forecast = model.predict(batch, 1)
        for name, (code, none, classes, scored) in TYPES.items():
            logits = (forecast.vehicle_intent_logits if code == schema.VEHICLE else forecast.pedestrian_intent_logits)[0]
            _, frame = scored_intention_frames(logits, batch, code, scored_class_mask(classes, scored))
            observed = batch.obs_vehicle_action if code == schema.VEHICLE else batch.obs_pedestrian_action
            last = ConstantVelocity.persisted_action(observed, none)[:, None].expand_as(frame)
            step = torch.arange(frame.shape[1])[None].expand_as(frame)
            for key, value in (("logits", logits[frame]), ("last", last[frame]), ("truth", batch.fut_intent[frame]),
                               ("step", step[frame])):
                out[name][key].append(value.numpy())
    return {name: {k: np.concatenate(v) for k, v in parts.items()} for name, parts in out.items()}


def scores(pred: np.ndarray, truth: np.ndarray, agent_type: str) -> tuple[float, float]:
    """(accuracy, balanced accuracy) as :class:`~loki_exp.metrics.IntentionAccuracy` defines them, from
    the confusion matrix of these frames (its state, so its balanced accuracy is the one scored)."""
    metric = IntentionAccuracy(agent_type, horizon=1)
    c = metric.num_classes
    metric.confusion = torch.from_numpy(np.bincount(truth * c + pred, minlength=c * c).reshape(c, c)).double()
    return float(metric.confusion.trace() / metric.confusion.sum()), float(metric.balanced_accuracy())


def schedule_table(frames: dict[str, np.ndarray], agent_type: str, classes: int, scored: tuple[int, ...],
                   horizon: int) -> pd.DataFrame:
    """Accuracy and balanced accuracy for every (b_first, b_last) of :data:`BIASES`, and persistence."""
    mask = np.full(classes, -np.inf)
    mask[list(scored)] = 0.0
    one_hot = np.eye(classes)[frames["last"]]
    fraction = frames["step"] / (horizon - 1)
    rows = [{"b_first": "persistence", "b_last": "", **dict(zip(("accuracy", "balanced"),
                                                                  scores(frames["last"], frames["truth"], agent_type)))}]
    for first, last in itertools.product(BIASES, BIASES):
        bias = first + (last - first) * fraction
        pred = (frames["logits"] + bias[:, None] * one_hot + mask).argmax(-1)
        rows.append({"b_first": first, "b_last": last,
                     **dict(zip(("accuracy", "balanced"), scores(pred, frames["truth"], agent_type)))})
    return pd.DataFrame(rows)


def departures(frames: dict[str, np.ndarray], classes: int, scored: tuple[int, ...]) -> pd.DataFrame:
    """Per truth class: its frames, those where the truth departs from the last observed action (by
    that action), and the heads' recall at b = 0 on all of them and on the departing ones."""
    mask = np.full(classes, -np.inf)
    mask[list(scored)] = 0.0
    pred, truth, last = (frames["logits"] + mask).argmax(-1), frames["truth"], frames["last"]
    rows = []
    for c in scored:
        of_class, departs = truth == c, (truth == c) & (last != c)
        rows.append({"truth": c, "frames": int(of_class.sum()), "departing": int(departs.sum()),
                     **{f"from {k}": int((departs & (last == k)).sum()) for k in range(classes)},
                     "heads recall b0": float((pred[of_class] == c).mean()) if of_class.any() else np.nan,
                     "heads recall b0, departing": float((pred[departs] == c).mean()) if departs.any() else np.nan})
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--stage", default="val")
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--out", type=Path, help="folder for <type>_<stage>.csv")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    frames = scored_frames(args.run_dir, args.stage, args.overrides)
    for name, (_, _, classes, scored) in TYPES.items():
        horizon = int(frames[name]["step"].max()) + 1
        table = schedule_table(frames[name], name, classes, scored, horizon)
        print(f"\n{name}, {args.stage}: {len(frames[name]['truth'])} frames")
        print(table.sort_values("balanced", ascending=False).head(12).to_string(index=False))
        print(table[table.b_first.eq(table.b_last) | table.b_first.eq("persistence")].to_string(index=False))
        moves = departures(frames[name], classes, scored)
        print(moves.to_string(index=False))
        if args.out:
            args.out.mkdir(parents=True, exist_ok=True)
            table.to_csv(args.out / f"{name}_{args.stage}.csv", index=False)
            moves.to_csv(args.out / f"{name}_{args.stage}_departures.csv", index=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
