"""Hand-made run folders for the results tests: metrics.json files with the keys MetricsJsonWriter
writes, ``.hydra/overrides.yaml`` and a sweep's ``sweep.json``.

``python tests/results_fixture.py tests/data/results_tree/runs`` rebuilds the committed tree that
``tests/test_results_reproduce.py`` tabulates (then ``make tables RUNS=tests/data/results_tree/runs
OUT=tests/data/results_tree`` rebuilds its expected tables): two sweeps, a failed job, an older run
without the newer metric keys, an intention method and two that have none.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from loki_exp.data import schema
from loki_exp.sweep import JobRecord, write_status

GROUPS = schema.CATEGORIES + ("all",)
PROTOCOLS = ("per_agent", "joint", "endpoint")
EXTRA = ("miss_rate", "brier_minFDE", "kde_nll")


def trajectory_keys(base: float, protocol: str = "per_agent", ns: Iterable[int] = (1, 20)) -> dict[str, float]:
    """Every (min)ADE/FDE key (all protocols at N > 1) and count key, each ``base`` (others + 0.5)."""
    keys: dict[str, float] = {}
    for n in ns:
        for group in GROUPS:
            for metric in (("ADE", "FDE") if n == 1 else ("minADE", "minFDE")):
                keys[f"test/N{n}/{metric}/{group}"] = base
                if n > 1:
                    for other in PROTOCOLS:
                        keys[f"test/N{n}/{metric}_{other}/{group}"] = base if other == protocol else base + 0.5
            keys[f"test/N{n}/count/{group}"] = 10
    return keys


def write_run(root: Path, name: str, experiment: str, seed: int, protocol: str = "per_agent",
              base: float = 1.0, data: str = "synth", split: str | None = None, oracle_hz: float | None = None,
              overrides: list[str] | None = None, **metrics: Any) -> Path:
    """A metrics.json as MetricsJsonWriter writes it; every category's keys get ``base`` unless given
    in ``metrics`` (``__`` stands for ``/``). ``overrides`` also writes ``.hydra/overrides.yaml``."""
    payload: dict[str, Any] = {
        "experiment": experiment, "model": "loki", "data": data, "seed": seed, "protocol": protocol,
        "overrides": overrides or [f"+experiment={experiment}", f"seed={seed}"],
        "config": {"data": {"split": split}, "model": {"oracle_intention_hz": oracle_hz},
                   "system": {"num_samples": [1, 20]}, "test": True}}
    payload.update(trajectory_keys(base, protocol))
    payload.update({key.replace("__", "/"): value for key, value in metrics.items()})
    path = root / name / "metrics.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=2, sort_keys=True) + "\n")
    if overrides is not None:
        (path.parent / ".hydra").mkdir(exist_ok=True)
        (path.parent / ".hydra" / "overrides.yaml").write_text("".join(f"- {o}\n" for o in overrides))
    return path


def intention_keys(rng: np.random.Generator, level: float) -> dict[str, Any]:
    """Accuracy, balanced accuracy, per-step accuracy (falling with the horizon) and confusion
    matrices of both agent types at N = 1 and N = 20."""
    keys: dict[str, Any] = {}
    for n in (1, 20):
        for agent, size in (("vehicle", schema.NUM_VEHICLE_INTENTS), ("pedestrian", schema.NUM_PEDESTRIAN_INTENTS)):
            acc = float(np.clip(level + (0.05 if n > 1 else 0) + rng.normal(0, 0.02), 0, 1))
            keys[f"test/N{n}/intent_acc/{agent}"] = round(acc, 4)
            keys[f"test/N{n}/intent_bacc/{agent}"] = round(acc - 0.1, 4)
            for step in range(1, 26):
                keys[f"test/N{n}/intent_acc_step/{agent}/{step:02d}"] = round(acc + 0.1 - 0.008 * step, 4)
            matrix = rng.integers(0, 20, size=(size, size)) + np.eye(size, dtype=int) * 60
            keys[f"test/N{n}/intent_confusion/{agent}"] = matrix.tolist()
    return keys


def extra_keys(rng: np.random.Generator, base: float) -> dict[str, float]:
    return {f"test/N20/{metric}/{group}": round(base * scale + rng.normal(0, 0.01), 4)
            for metric, scale in zip(EXTRA, (0.2, 1.5, 3.0)) for group in GROUPS}


def build_tree(root: Path) -> None:
    """The committed fixture tree (see the module docstring); deterministic."""
    rng = np.random.default_rng(0)
    table = root / "table2_3"
    records = []
    methods = (("cv", 2.0, "per_agent", 0.5), ("pecnet", 1.5, "endpoint", None), ("ours_ic_sg", 1.0, "per_agent", 0.6))
    for experiment, base, protocol, intention in methods:
        for seed in (1, 2, 3):
            overrides = [f"+experiment={experiment}", f"seed={seed}", "debug=smoke", "profile=smoke"]
            name = f"+experiment={experiment},debug=smoke,profile=smoke,seed={seed}"
            record = JobRecord(index=len(records), dir=name, overrides=overrides, status="complete",
                               identity={"experiment": experiment, "model": experiment, "data": "synth", "seed": seed,
                                         "protocol": protocol, "split": None, "oracle_intention_hz": None})
            records.append(record)
            if experiment == "ours_ic_sg" and seed == 3:  # the job raised: no metrics.json
                record.status, record.error = "failed", "RuntimeError: loss is NaN"
                continue
            value = round(base + rng.normal(0, 0.05), 4)
            metrics: dict[str, Any] = {} if intention is None else intention_keys(rng, intention)
            if not (experiment == "pecnet" and seed == 3):  # an older run: no extra metrics
                metrics.update(extra_keys(rng, value))
            metrics = {k.replace("/", "__"): v for k, v in metrics.items()}
            write_run(table, name, experiment, seed, protocol, base=value, overrides=overrides, **metrics)
    write_status(table, records, {"config_name": "table2_3", "sweep_dir": "multirun/table2_3/fixture"})
    frequency = root / "annotation_frequency"
    for hz in (5.0, 1.0):
        for seed in (1, 2):
            overrides = ["+experiment=ours_ic_oracle", f"model.oracle_intention_hz={hz}", f"seed={seed}"]
            name = f"+experiment=ours_ic_oracle,model.oracle_intention_hz={hz},seed={seed}"
            write_run(frequency, name, "ours_ic_oracle", seed, base=round(1.0 + 0.2 / hz + rng.normal(0, 0.02), 4),
                      oracle_hz=hz, overrides=overrides)


if __name__ == "__main__":
    build_tree(Path(sys.argv[1]))
