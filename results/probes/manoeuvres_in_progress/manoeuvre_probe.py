"""Agents caught mid-manoeuvre: what part of the LOKI model's forecast loses to constant velocity.

    LOKI_EXP_CACHE=... OMP_NUM_THREADS=1 python results/probes/manoeuvres_in_progress/manoeuvre_probe.py \
        RUN_DIR --stage heldout_traffic [--set model.X=Y ...]

``by_action`` found two groups, by last observed action, where the main job's z = 0 forecast is
worse than the constant-velocity reference on validation and on the traffic draw: vehicles seen
changing lanes (much larger sideways error) and, on the traffic draw, pedestrians seen crossing
(too little progress). Per group (agent type x last observed action; the ADE-scored agents with a
known endpoint), this decodes the same agents from

* the z = 0 goal (the run's N = 1), the ground-truth goal (teacher forcing), the model's N = 20
  goals (best of them), and reports the reference's ADE (best k = 1-5 per type, the tables');
* the same z = 0 goal with the intention the decoder is conditioned on replaced by the last
  observed action's one-hot (``persisted``) or by the true future intention (``true``, the
  annotation-frequency study's oracle at 5 Hz), so that a group whose forecast follows a wrong
  intention shows it;

and the z = 0 endpoint's error along and across the last observed step, against the reference's.
It is a diagnosis, not a metric: nothing here is a table's number.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import pandas as pd
import torch

from loki_exp.data import schema
from loki_exp.evaluate import load_split
from loki_exp.metrics import sample_errors, scored_agents
from loki_exp.models.cv import ConstantVelocity
from loki_exp.models.loki import oracle_intentions
from loki_exp.results.by_action import endpoint_error_parts

def last_action(batch) -> torch.Tensor:
    """[A] the last observed action's class of each agent (its own type's vocabulary)."""
    vehicle = batch.agent_type == schema.VEHICLE
    return torch.where(vehicle, batch.obs_vehicle_action[:, -1], batch.obs_pedestrian_action[:, -1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--stage", default="val")
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--batch-size", type=int, default=8)
    args = parser.parse_args()
    run, samples = load_split(args.run_dir, "best", args.stage, 1, args.overrides)
    model = run.system.model.eval()
    reference_model = ConstantVelocity(k_vehicle=1, k_pedestrian=5)  # the tables' best k per type
    sums: dict[tuple[str, str], dict[str, float]] = defaultdict(lambda: defaultdict(float))
    for start in range(0, len(samples), args.batch_size):
        batch = run.datamodule.collate(list(samples[start:start + args.batch_size]))
        with torch.no_grad():
            frame, cv_step = model.frames(batch)
            context, decoder_context = model.encode(batch, frame, cv_step)
            z0 = model.sample_goals(batch, context, 1, cv_step)
            decode = lambda goals: model.forecast_goals(batch, decoder_context, goals, frame, cv_step).traj
            trajectories = {
                "z = 0": decode(z0),
                "ground-truth goal": decode(model.ground_truth_goal(batch, frame, cv_step)[None]),
                "best of 20": decode(model.sample_goals(batch, context, 20, cv_step)),
            }
            steps = batch.t_fut
            for name, labels in (("persisted", last_action(batch)[:, None].expand(-1, steps)),
                                 ("true", oracle_intentions(batch.fut_intent, batch.agent_type, 1))):
                model._oracle_labels = lambda _batch, labels=labels: labels  # the instance's, this probe only
                trajectories[f"z = 0, {name} intention in"] = decode(z0)
            del model._oracle_labels
            reference = reference_model.predict(batch, 1).traj
        ade = {name: sample_errors(traj, batch.fut_pos, batch.fut_valid)[0].amin(0)
               for name, traj in trajectories.items()}
        along, across = endpoint_error_parts(trajectories["z = 0"][0, :, -1], batch)
        action = last_action(batch)
        known = scored_agents(batch) & batch.fut_valid[:, -1]
        for code, type_name, vocabulary, category in (
                (schema.VEHICLE, "vehicle", schema.VEHICLE_INTENTS, "vehicle"),
                (schema.PEDESTRIAN, "pedestrian", schema.PEDESTRIAN_INTENTS, "pedestrian")):
            ref_ade = sample_errors(reference, batch.fut_pos, batch.fut_valid)[0][0]
            ref_along, ref_across = endpoint_error_parts(reference[0, :, -1], batch)
            chosen = known & (batch.agent_type == code) & batch.category[:, schema.CATEGORIES.index(category)]
            for cls in action[chosen].unique().tolist():
                group = chosen & (action == cls)
                for key in ((type_name, vocabulary[cls]), (type_name, "all")):
                    row = sums[key]
                    row["agents"] += int(group.sum())
                    for name, values in ade.items():
                        row[f"ADE {name}"] += float(values[group].sum())
                    row["ADE reference"] += float(ref_ade[group].sum())
                    row["along z = 0"] += float(along[group].sum())
                    row["along reference"] += float(ref_along[group].sum())
                    row["across z = 0"] += float(across[group].sum())
                    row["across reference"] += float(ref_across[group].sum())
    rows = [{"type": key[0], "last observed action": key[1], "agents": int(row["agents"]),
             **{name: value / max(row["agents"], 1) for name, value in row.items() if name != "agents"}}
            for key, row in sorted(sums.items())]
    table = pd.DataFrame(rows)
    with pd.option_context("display.width", 250, "display.max_columns", 30, "display.precision", 3):
        print(table.to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
