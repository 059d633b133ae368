"""``python -m loki_exp.results.paired RUN_DIR [--against RUN_B]``: a trained run's ADE (N = 1, or
minADE over ``--samples`` N) against the constant-velocity reference, or against another trained
run, on the same agents, with a bootstrap confidence interval over scenarios.

The targets of the main job are ratios to constant velocity, measured on a test split of a few
scenarios (13 for preset ``small``). Its windows slide by one frame inside a scenario, so they are
far from independent draws, and a ratio's spread across splits is set by the scenarios, not by the
thousands of scored agents. So the unit of resampling is the scenario (the unit LOKI splits by):
each replicate draws the split's scenarios with replacement and recomputes, per category, the ratio
of the model's summed ADE to the reference's over the same scored agents (a paired ratio). The
interval is the percentile interval of the replicates (``level``, 95 % by default).

At N = 1 the model's figures are the run's own test ADE exactly (z = 0 is deterministic). For N > 1
the error is the per-agent minADE over N samples drawn here (seeded with the seed of the last run
loaded, RUN_B's with ``--against``, and not in the order the run's test drew them), so it matches
the run's minADE to within sampling noise.
Against another run (``--against``), both score the same N and must hold the same windows: the
comparison of two methods or ablations paired by agent, which seed-to-seed spreads cannot give.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import pandas as pd
import torch

from loki_exp.cli import add_out, print_table, run_command, run_parser
from loki_exp.data.batch import SceneBatch, SceneSample
from loki_exp.evaluate import load_split
from loki_exp.metrics import GROUPS, category_masks, sample_errors, scored_agents
from loki_exp.models.base import ForecastModel
from loki_exp.models.cv import ConstantVelocity


def scenario_sums(model: ForecastModel, reference: ForecastModel, samples: Sequence[SceneSample],
                  collate: Callable[[list[SceneSample]], SceneBatch], batch_size: int,
                  num_samples: int = 1, reference_samples: int = 1) -> pd.DataFrame:
    """Per (scenario, group): the summed (min)ADE of ``model`` over ``num_samples`` samples and of
    ``reference`` over ``reference_samples``, over the scored agents of
    :data:`~loki_exp.metrics.GROUPS`, and their count (columns scenario, group, model, reference, agents)."""
    parts = []
    for start in range(0, len(samples), batch_size):
        chunk = list(samples[start:start + batch_size])
        batch = collate(chunk)
        with torch.no_grad():
            forecasts = model.predict(batch, num_samples), reference.predict(batch, reference_samples)
        errors = [sample_errors(f.traj, batch.fut_pos, batch.fut_valid)[0].min(0).values.numpy() for f in forecasts]
        scenario = np.array([chunk[s].scenario for s in batch.scene.tolist()])
        for group, mask in zip(GROUPS, category_masks(batch, scored_agents(batch)).numpy()):
            parts.append(pd.DataFrame({"scenario": scenario[mask], "group": group,
                                       "model": errors[0][mask], "reference": errors[1][mask]}))
    frame = pd.concat(parts, ignore_index=True)
    return (frame.groupby(["scenario", "group"], sort=True)
            .agg(model=("model", "sum"), reference=("reference", "sum"), agents=("model", "size"))
            .reset_index())


def bootstrap_ratios(sums: pd.DataFrame, resamples: int = 2000, seed: int = 0, level: float = 0.95) -> pd.DataFrame:
    """Per group: mean ADE of model and reference, their ratio, and the ``level`` percentile
    interval of the ratio over ``resamples`` draws of the scenarios with replacement."""
    if not 0.0 < level < 1.0 or resamples < 1:
        raise ValueError(f"need 0 < level < 1 and resamples >= 1, got {level}, {resamples}")
    scenarios = np.array(sorted(sums["scenario"].unique()))
    draws = np.random.default_rng(seed).integers(0, len(scenarios), size=(resamples, len(scenarios)))
    weight = np.stack([np.bincount(row, minlength=len(scenarios)) for row in draws])  # [B, S] multiplicities
    rows = []
    for group in [g for g in GROUPS if g in set(sums["group"])]:
        table = (sums[sums["group"] == group].set_index("scenario")[["model", "reference", "agents"]]
                 .reindex(scenarios, fill_value=0))
        model, reference = weight @ table["model"].to_numpy(), weight @ table["reference"].to_numpy()
        ratios = model[reference > 0] / reference[reference > 0]  # a replicate without the group is skipped
        low, high = np.quantile(ratios, [(1 - level) / 2, (1 + level) / 2])
        agents = int(table["agents"].sum())
        rows.append({"group": group, "model_ade": table["model"].sum() / agents,
                     "reference_ade": table["reference"].sum() / agents,
                     "ratio": table["model"].sum() / table["reference"].sum(), "low": low, "high": high,
                     "scenarios": int((table["agents"] > 0).sum()), "agents": agents})
    return pd.DataFrame(rows)


def check_same_windows(samples: Sequence[SceneSample], other: Sequence[SceneSample], name: str,
                       other_name: str) -> None:
    """Two runs are compared agent by agent only on the same windows (same data, preset and split)."""
    keys, other_keys = [(s.scenario, s.anchor_frame) for s in samples], [(s.scenario, s.anchor_frame) for s in other]
    if keys != other_keys:
        first = next((i for i, (a, b) in enumerate(zip(keys, other_keys)) if a != b), min(len(keys), len(other_keys)))
        raise ValueError(f"{name} scores {len(keys)} windows and {other_name} {len(other_keys)}, first different at "
                         f"#{first}: expected both runs on the same data, preset and split")


def paired_ratios(run_dir: Path, stage: str = "test", which: str = "best", k_vehicle: int = 1, k_pedestrian: int = 5,
                  resamples: int = 2000, level: float = 0.95, num_samples: int = 1,
                  against: Path | None = None, heldout_seed: int = 1) -> pd.DataFrame:
    """The table for ``run_dir``'s checkpoint on ``stage`` (:func:`~loki_exp.evaluate.load_split`)
    against ``ConstantVelocity(k_vehicle, k_pedestrian)``, or against the checkpoint of the run
    ``against`` at the same N."""
    # load_split seeds every RNG with the run's seed (again with ``against``'s)
    run, samples = load_split(run_dir, which, stage, heldout_seed)
    reference, reference_samples = ConstantVelocity(k_vehicle, k_pedestrian), 1
    if against is not None:
        other, other_samples = load_split(against, which, stage, heldout_seed)
        check_same_windows(samples, other_samples, str(run_dir), str(against))
        reference, reference_samples = other.system.model, num_samples
    sums = scenario_sums(run.system.model, reference, samples, run.datamodule.collate, run.datamodule.eval_batch_size,
                         num_samples, reference_samples)
    return bootstrap_ratios(sums, resamples=resamples, level=level)


def main(argv: Sequence[str] | None = None) -> int:
    parser = run_parser("python -m loki_exp.results.paired", __doc__,
                        stage_help="split (train: the generalisation gap, against the same reference)")
    parser.add_argument("--against", type=Path, default=None, help="another trained run as the reference (same N)")
    parser.add_argument("--k-vehicle", type=int, default=1, help="velocities averaged by the reference (vehicles)")
    parser.add_argument("--k-pedestrian", type=int, default=5, help="(pedestrians)")
    parser.add_argument("--samples", type=int, default=1, help="N: the model's minADE over N samples (default 1)")
    parser.add_argument("--resamples", type=int, default=2000)
    parser.add_argument("--level", type=float, default=0.95)
    args = add_out(parser).parse_args(argv)

    def report() -> None:
        table = paired_ratios(args.run_dir, args.stage, args.ckpt, args.k_vehicle, args.k_pedestrian,
                              args.resamples, args.level, args.samples, args.against, args.heldout_seed)
        print_table(table, args.out)

    return run_command(report)


if __name__ == "__main__":
    sys.exit(main())
