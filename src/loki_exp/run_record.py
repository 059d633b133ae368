"""metrics.json: the one function that builds a run's record, and the one that writes it.

Training (:class:`~loki_exp.callbacks.MetricsJsonWriter`) and ``loki_exp.evaluate`` both call
:func:`metrics_record` with (identity, results, checkpoint info) and :func:`update_metrics_file`, so
the file's layout has one owner. Keys (see docs/running.md): the identity of
:func:`loki_exp.pipeline.run_identity`; every flat metric key of each stage's results; and, when
a best checkpoint is known, ``best_checkpoint`` (relative to the run folder) and
``best/<monitored metric>``; for a training run, its cost so far (:class:`RunClock`: ``cost/wall_s``,
``cost/cpu_s``, ``cost/peak_rss_mb``, and ``cost/threads``, the torch threads it ran on), so that a
sweep's cost is the sum over its runs' files however many launches (resumes) it took; and
``machine`` (:func:`machine`), because the last digits of a trained model's numbers depend on the CPU
it ran on: the same commit, seed and thread count reproduce bit for bit on one machine and moved by
up to 1 % on another (docs/running.md, "Reproducing a number").
"""

from __future__ import annotations

import json
import math
import os
import platform
import resource
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import lightning as L
import torch


@dataclass(frozen=True)
class CheckpointInfo:
    """The best checkpoint a run knows of: its path (relative to the run folder when inside it) and
    the monitored metric's name and best value (None when the callback recorded none)."""

    path: str
    monitor: str | None = None
    score: float | None = None


def checkpoint_info(trainer: L.Trainer, run_dir: Path) -> CheckpointInfo | None:
    """The trainer's best checkpoint as :class:`CheckpointInfo`, None when there is none."""
    callback = trainer.checkpoint_callback
    if callback is None or not getattr(callback, "best_model_path", ""):
        return None
    best = Path(callback.best_model_path)
    try:
        path = str(best.resolve().relative_to(run_dir.resolve()))
    except ValueError:
        path = str(best)
    score = None if callback.best_model_score is None else float(callback.best_model_score)
    return CheckpointInfo(path=path, monitor=callback.monitor, score=score)


class RunClock:
    """Wall and CPU seconds (this process and its finished children: data workers, DDP workers) since
    it was made, the peak resident memory so far of the process or of its largest finished child (a
    sweep's jobs share one process, so this is a peak over the jobs run until then), and the torch
    thread count (``threads: auto`` picks it at the start of a run: the cost and the last bits of
    the numbers depend on it)."""

    def __init__(self) -> None:
        self.wall_start, self.cpu_start = time.monotonic(), self.cpu_seconds()

    @staticmethod
    def cpu_seconds() -> float:
        usage = [resource.getrusage(who) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
        return sum(u.ru_utime + u.ru_stime for u in usage)

    def record(self) -> dict[str, float]:
        # kilobytes on Linux; the children's figure is the largest finished child's (a DDP worker)
        peak_kb = max(resource.getrusage(who).ru_maxrss for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
        return {"cost/wall_s": round(time.monotonic() - self.wall_start, 1),
                "cost/cpu_s": round(self.cpu_seconds() - self.cpu_start, 1),
                "cost/peak_rss_mb": round(peak_kb / 1024.0, 1),
                "cost/threads": torch.get_num_threads()}


def machine() -> dict[str, str]:
    """What a run's floating-point results depend on besides its config: the CPU model, the vector
    instructions torch's kernels use on it, and the torch build."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as info:
            cpu = next((line.split(":", 1)[1].strip() for line in info if line.startswith("model name")), cpu)
    except OSError:
        pass
    return {"cpu": cpu, "cpu_capability": torch.backends.cpu.get_cpu_capability(), "torch": torch.__version__}


def metrics_record(identity: Mapping[str, Any], results: Mapping[str, Mapping[str, Any]],
                   checkpoint: CheckpointInfo | None, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The metrics.json record: identity, then every stage's flat results, the checkpoint keys, and
    ``extra`` (e.g. what an evaluation scored) last, so later parts win on a shared key."""
    record: dict[str, Any] = dict(identity)
    for stage_results in results.values():
        record.update(stage_results)
    if checkpoint is not None:
        record["best_checkpoint"] = checkpoint.path
        if checkpoint.score is not None:
            record[f"best/{checkpoint.monitor}"] = checkpoint.score
    record.update(extra or {})
    return record


def json_safe(value: Any) -> Any:
    """NaN/inf become null (strict JSON); nested lists are converted element-wise."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    return value


def write_json_atomic(path: Path, payload: Mapping[str, Any]) -> None:
    """Write through a temporary file and rename, so a crash never leaves half a metrics.json."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(json_safe(dict(payload)), indent=2, sort_keys=True, allow_nan=False) + "\n")
    os.replace(tmp, path)


def update_metrics_file(path: Path, record: Mapping[str, Any]) -> dict[str, Any]:
    """Merge ``record`` into the file at ``path`` (its other keys are kept) and return the result.

    Merging, not replacing: the test pass of ``ddp_spawn`` runs in fresh processes that never saw
    the fit's validation results, and an evaluation adds to a run's file.
    """
    existing = json.loads(path.read_text()) if path.is_file() else {}
    merged = {**existing, **record}
    write_json_atomic(path, merged)
    return merged


def write_run_record(path: Path, identity: Mapping[str, Any], results: Mapping[str, Mapping[str, Any]],
                     trainer: L.Trainer, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The run's record (its checkpoints found beside ``path``) merged into ``path``: what training
    and evaluation both write."""
    return update_metrics_file(path, metrics_record(identity, results, checkpoint_info(trainer, path.parent), extra))
