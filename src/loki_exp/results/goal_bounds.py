"""``python -m loki_exp.results.goal_bounds RUN_DIR [--stage val] [--draws 200]``: what the goals of a
trained LOKI run allow, so that a change can be aimed at the part that limits a figure.

The LOKI decoder follows a goal; its N = 1 figure decodes the z = 0 goal and its N = 20 figure the
20 goals that ``sample_goals`` chooses (the k-means centres of the candidate draws). Per agent type
(the ADE categories: pedestrians, vehicles that move) this decodes, on the same agents, from

* ``z = 0``: the N = 1 forecast's goal (its ADE is the run's N = 1 ADE);
* ``ground truth``: the true endpoint (teacher forcing): what the decoder makes of a perfect goal;
* ``best of 20``: the model's own N = 20 goals (the run's minADE, up to the random draw);
* ``best of M draws``: M goals drawn at the N = 20 truncation σ, the best one per agent: how much
  of the goal distribution's mass lies near the truth, whichever 20 points summarise it;
* ``straight to ...`` (no decoder): the model's constant-velocity path with a correction that grows
  linearly to an endpoint, p^k = p_cv^k + (k / T)(G − p_cv^T), for the true endpoint, the z = 0
  goal and (best of them) the N = 20 goals. If a straight row is below its decoded row, the
  decoder loses what its goal gives (it does not reach the goal, or bends away from the path).

and the intention frame accuracy of the single-goal rows (z = 0, ground truth). If the ground
truth decodes no better than the best of 20, the decoder, not the goals, bounds N = 20; if the
best of M draws is far below the best of 20, the choice of 20 points does.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable, Sequence

import pandas as pd
import torch
from torch import Tensor

from loki_exp.cli import add_out, add_set, print_table, run_command, run_parser
from loki_exp.data import schema
from loki_exp.data.batch import SceneBatch, SceneSample
from loki_exp.evaluate import load_split
from loki_exp.metrics import sample_errors, scored_agents
from loki_exp.models.loki import LokiModel
from loki_exp.results.by_action import TYPES, correct_intention_frames

SINGLE_GOALS = ("z = 0", "ground truth")
STRAIGHT = {"ground truth": "straight to ground truth", "z = 0": "straight to z = 0",
            "best of N": "straight, best of N"}


def straight_to_endpoint(model: LokiModel, batch: SceneBatch, endpoint: Tensor) -> Tensor:
    """[..., A, T, 2] world metres: the model's constant-velocity path (its ``cv_k_*`` bases) bent
    linearly so that it ends at ``endpoint`` [..., A, 2]: p^k = p_cv^k + (k / T)(endpoint − p_cv^T)."""
    steps = torch.arange(1, batch.t_fut + 1, dtype=endpoint.dtype, device=endpoint.device)
    cv = batch.last_obs_pos[:, None] + model.constant_velocity.velocity(batch)[:, None] * (steps[:, None] * batch.dt)
    return cv + (steps / batch.t_fut)[:, None] * (endpoint - cv[:, -1])[..., None, :]


def goal_rows(model: LokiModel, samples: Sequence[SceneSample], collate: Callable[[list[SceneSample]], SceneBatch],
              batch_size: int, draws: int, num_samples: int = 20) -> pd.DataFrame:
    """One row per agent type: its ADE-scored agents with a known endpoint, the mean ADE of each goal
    choice, and the single goals' intention accuracy (NaN without intention frames)."""
    sums = {name: {"agents": 0, **{goal: 0.0 for goal in (*SINGLE_GOALS, *STRAIGHT.values(), "best of N", "best of M")},
                   **{f"frames {goal}": 0 for goal in SINGLE_GOALS}, **{f"correct {goal}": 0 for goal in SINGLE_GOALS}}
            for name, *_ in TYPES}
    for start in range(0, len(samples), batch_size):
        batch = collate(list(samples[start:start + batch_size]))
        with torch.no_grad():
            frame, cv_step = model.frames(batch)
            context, decoder_context = model.encode(batch, frame, cv_step)
            decode = lambda goals: model.forecast_goals(batch, decoder_context, goals, frame, cv_step)
            sigma = model.truncation_sigma(num_samples, batch.agent_type)
            goals = {"z = 0": model.sample_goals(batch, context, 1, cv_step),
                     "ground truth": model.ground_truth_goal(batch, frame, cv_step)[None],
                     "best of N": model.sample_goals(batch, context, num_samples, cv_step),
                     "best of M": model.goal_proposal.sample(context, draws, sigma)}
            decoded = {name: decode(g) for name, g in goals.items()}
            single = {name: decoded[name] for name in SINGLE_GOALS}
            trajectories = {name: f.traj for name, f in decoded.items()}
            for name, row in STRAIGHT.items():
                endpoints = model.goal_endpoints(batch, goals[name], frame, cv_step)
                trajectories[row] = straight_to_endpoint(model, batch, endpoints)
        ade = {goal: sample_errors(traj, batch.fut_pos, batch.fut_valid)[0].amin(0)
               for goal, traj in trajectories.items()}
        for name, code, _, _, scored_class, category in TYPES:
            agents = (scored_agents(batch) & (batch.agent_type == code) & batch.fut_valid[:, -1]
                      & batch.category[:, schema.CATEGORIES.index(category)])
            sums[name]["agents"] += int(agents.sum())
            for goal, values in ade.items():
                sums[name][goal] += float(values[agents].sum())
            for goal, forecast in single.items():
                counted = correct_intention_frames(forecast, batch, code, scored_class)
                if counted is not None:  # IC off: no intention heads
                    sums[name][f"correct {goal}"] += int(counted[0].sum())
                    sums[name][f"frames {goal}"] += int(counted[1].sum())
    rows = []
    for name, total in sums.items():
        n = max(total["agents"], 1)
        row = {"type": name, "agents": total["agents"]}
        row.update({f"ADE {goal}": total[goal] / n
                    for goal in (*SINGLE_GOALS, STRAIGHT["ground truth"], STRAIGHT["z = 0"])})
        row.update({f"minADE best of {num_samples}": total["best of N"] / n,
                    f"minADE best of {num_samples}, straight": total[STRAIGHT["best of N"]] / n,
                    f"minADE best of {draws} draws": total["best of M"] / n})
        row.update({f"intent acc {goal}": total[f"correct {goal}"] / total[f"frames {goal}"]
                    if total[f"frames {goal}"] else float("nan") for goal in SINGLE_GOALS})
        rows.append(row)
    return pd.DataFrame(rows)


def goal_bounds(run_dir: Path, stage: str = "val", which: str = "best", draws: int = 200,
                batch_size: int = 8, heldout_seed: int = 1, overrides: Sequence[str] = ()) -> pd.DataFrame:
    """The table for ``run_dir``'s checkpoint on ``stage`` (:func:`~loki_exp.evaluate.load_split`,
    with ``overrides``; seeded with the run's seed)."""
    run, samples = load_split(run_dir, which, stage, heldout_seed, overrides)
    model = run.system.model
    if not isinstance(model, LokiModel):
        raise ValueError(f"{run_dir}: goal_bounds decodes a LOKI model's goals; this run trained {type(model).__name__}")
    num_samples = max(run.system.num_samples)
    return goal_rows(model, samples, run.datamodule.collate, batch_size, draws, num_samples)


def main(argv: Sequence[str] | None = None) -> int:
    parser = run_parser("python -m loki_exp.results.goal_bounds", __doc__, default_stage="val",
                        run_help="a trained LOKI run's folder (with .hydra/ and checkpoints/)")
    parser.add_argument("--draws", type=int, default=200, help="M: goals drawn for the 'best of M draws' column")
    parser.add_argument("--batch-size", type=int, default=8, help="windows per batch (M graph copies each)")
    args = add_out(add_set(parser)).parse_args(argv)
    return run_command(lambda: print_table(goal_bounds(args.run_dir, args.stage, args.ckpt, args.draws,
                                                       args.batch_size, args.heldout_seed, args.overrides), args.out))


if __name__ == "__main__":
    sys.exit(main())
