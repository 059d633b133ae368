"""metrics.json has one builder: identity, results, checkpoint info, extra, in that order of precedence."""

from __future__ import annotations

import json
import math
from pathlib import Path

import torch

from loki_exp import run_record
from loki_exp.run_record import CheckpointInfo, metrics_record, update_metrics_file


def test_record_merges_identity_results_checkpoint_and_extra() -> None:
    identity = {"experiment": "ours", "seed": 3}
    results = {"val": {"val/N1/ADE/all": 1.5}, "test": {"test/N1/ADE/all": 2.0, "seed": 99}}
    checkpoint = CheckpointInfo(path="checkpoints/best.ckpt", monitor="val/N20/minADE/all", score=0.75)
    record = metrics_record(identity, results, checkpoint, {"evaluated_stage": "test"})
    assert record == {"experiment": "ours", "seed": 99, "val/N1/ADE/all": 1.5, "test/N1/ADE/all": 2.0,
                      "best_checkpoint": "checkpoints/best.ckpt", "best/val/N20/minADE/all": 0.75,
                      "evaluated_stage": "test"}


def test_record_without_checkpoint_or_score() -> None:
    assert metrics_record({"seed": 1}, {}, None) == {"seed": 1}
    record = metrics_record({}, {}, CheckpointInfo(path="/abs/best.ckpt", monitor="m", score=None))
    assert record == {"best_checkpoint": "/abs/best.ckpt"}


def test_update_keeps_other_keys_and_writes_strict_json(tmp_path: Path) -> None:
    path = tmp_path / "run" / "metrics.json"
    update_metrics_file(path, {"val/N1/ADE/all": 1.0, "seed": 0})
    merged = update_metrics_file(path, {"test/N1/ADE/all": math.nan, "seed": 1})
    assert merged["val/N1/ADE/all"] == 1.0 and merged["seed"] == 1
    assert json.loads(path.read_text()) == {"val/N1/ADE/all": 1.0, "test/N1/ADE/all": None, "seed": 1}
    assert not (tmp_path / "run" / "metrics.json.tmp").exists()


def test_run_clock_counts_this_runs_wall_and_cpu_time_only(monkeypatch) -> None:
    """A clock made after 100 CPU s and 1,000 wall s of earlier jobs counts only what follows."""
    clock_now = {"wall": 1000.0, "cpu": 100.0}
    monkeypatch.setattr(run_record.time, "monotonic", lambda: clock_now["wall"])
    monkeypatch.setattr(run_record.RunClock, "cpu_seconds", staticmethod(lambda: clock_now["cpu"]))
    clock = run_record.RunClock()
    clock_now.update(wall=1090.04, cpu=145.26)
    record = clock.record()
    assert record["cost/wall_s"] == 90.0 and record["cost/cpu_s"] == 45.3
    assert record["cost/peak_rss_mb"] > 10  # this test process holds at least the interpreter and torch


def test_run_clock_sees_real_cpu_work() -> None:
    clock = run_record.RunClock()
    total = 0
    while clock.record()["cost/cpu_s"] < 0.2:  # busy work until the process has spent 0.2 s of CPU
        total += sum(range(10_000))
    record = clock.record()
    assert record["cost/cpu_s"] >= 0.2 and record["cost/wall_s"] >= 0.1


def test_machine_names_the_cpu_its_vector_kernels_and_torch() -> None:
    described = run_record.machine()
    assert set(described) == {"cpu", "cpu_capability", "torch"}
    assert described["torch"] == torch.__version__
    assert described["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert described["cpu"]  # a non-empty name (the model name of /proc/cpuinfo on Linux)
