"""Probe: the N = 1 forecast as the mean of several trained runs' z = 0 forecasts (a seed ensemble),
against constant velocity, paired by agent with the bootstrap of ``loki_exp.results.paired``.

``python results/probes/seed_ensemble/ensemble_eval.py --stage val RUN [RUN ...]`` prints the
ensemble's table, then each member's alone, all on the same windows.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import torch

from loki_exp.data.batch import Forecast, SceneBatch
from loki_exp.evaluate import load_split
from loki_exp.models.base import ForecastModel
from loki_exp.models.cv import ConstantVelocity
from loki_exp.results.paired import bootstrap_ratios, check_same_windows, scenario_sums


class MeanOfMembers(ForecastModel):
    """The members' N = 1 trajectories averaged point by point (the L2-optimal combination)."""

    def __init__(self, members: list[ForecastModel]) -> None:
        super().__init__()
        self.members = torch.nn.ModuleList(members)

    def loss(self, batch: SceneBatch) -> dict[str, torch.Tensor]:
        raise NotImplementedError("evaluation only")

    def predict(self, batch: SceneBatch, num_samples: int) -> Forecast:
        forecasts = [m.predict(batch, num_samples) for m in self.members]
        return dataclasses.replace(forecasts[0], traj=torch.stack([f.traj for f in forecasts]).mean(0))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--stage", default="val")
    args = parser.parse_args()
    loaded = [load_split(run, "best", args.stage) for run in args.runs]
    for (_, samples), run in zip(loaded[1:], args.runs[1:]):
        check_same_windows(loaded[0][1], samples, str(args.runs[0]), str(run))
    first, samples = loaded[0]
    reference = ConstantVelocity(1, 5)
    models = {"ensemble": MeanOfMembers([r.system.model for r, _ in loaded])}
    models.update({str(run): r.system.model for run, (r, _) in zip(args.runs, loaded)})
    for name, model in models.items():
        sums = scenario_sums(model, reference, samples, first.datamodule.collate, first.datamodule.eval_batch_size)
        table = bootstrap_ratios(sums)
        print(f"## {name} ({args.stage})")
        print(table[["group", "model_ade", "reference_ade", "ratio", "low", "high"]].to_string(index=False))


if __name__ == "__main__":
    main()
