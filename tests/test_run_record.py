"""metrics.json has one builder: identity, results, checkpoint info, extra, in that order of precedence."""

from __future__ import annotations

import json
import math
from pathlib import Path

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
