"""Resumable sweeps: which jobs of a Hydra multirun are finished, which failed, which still have to run.

The sweeper :class:`hydra_plugins.loki_exp_sweeper.resumable_sweeper.ResumableSweeper` (selected by
every file of ``sweeps/``) uses this module to

* skip, when asked to resume (``hydra.sweeper.resume=true`` with ``hydra.sweep.dir`` named), every
  job whose ``metrics.json`` is complete (:func:`metrics_complete`), so that an interrupted sweep only
  loses the job that was in flight;
* record the whole grid in ``<sweep dir>/sweep.json`` (:func:`write_status`): every job's folder,
  overrides, identity and the outcome of its last launch. ``loki_exp.results`` reads it to mark the
  cells of jobs that failed or never ran as missing, instead of averaging fewer seeds silently;
* end the sweep with :class:`SweepFailed` naming every failed job, after all the others ran.

``python -m loki_exp.sweep status SWEEP_DIR`` prints each job's state as found on disk now and, from
the finished jobs' ``cost/...`` keys (runs older than those keys have none), their wall and CPU time
and the totals: the sweep's measured cost, however many launches it took. This module
is imported when Hydra scans its plugins, so it must stay light (no torch, no pandas).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

from loki_exp.metric_keys import metric_key

#: Identity keys every metrics.json carries (written by loki_exp.callbacks.MetricsJsonWriter).
IDENTITY: tuple[str, ...] = ("experiment", "model", "data", "seed", "protocol")
STATUS_FILE = "sweep.json"
METRICS_FILE = "metrics.json"

#: Job states. ``complete``: its metrics.json is complete; ``skipped``: complete before this launch
#: (resume); ``failed``: the job raised; ``pending``: not launched yet or killed while in flight.
COMPLETE, SKIPPED, FAILED, PENDING = "complete", "skipped", "failed", "pending"


class SweepFailed(RuntimeError):
    """Some jobs of a sweep failed; the message names each with its error and folder."""


def incomplete_reason(payload: Any) -> str | None:
    """Why a metrics.json payload is not a finished run (None: it is).

    Finished means: the run's identity is there and, unless the run was configured with
    ``test=false``, the test keys of every N it was configured with (``test/N<n>/count/all``), which
    MetricsJsonWriter only writes after the test of the best checkpoint.
    """
    if not isinstance(payload, dict):
        return f"not a JSON object ({type(payload).__name__})"
    missing = [key for key in IDENTITY if key not in payload]
    if missing:
        return f"missing identity keys {missing}"
    config = payload.get("config") or {}
    if config.get("test", True) is False:
        return None
    num_samples = (config.get("system") or {}).get("num_samples") or [1]
    absent = [key for key in (metric_key("test", n, "count", "all") for n in num_samples) if key not in payload]
    return f"no test results ({', '.join(absent)} absent)" if absent else None


def metrics_state(path: Path) -> tuple[bool, str]:
    """(complete, reason) for the metrics.json at ``path``."""
    if not path.is_file():
        return False, "no metrics.json"
    try:
        payload = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        return False, f"unreadable metrics.json ({err})"
    reason = incomplete_reason(payload)
    return reason is None, reason or "complete"


def job_cost(path: Path) -> tuple[float, float] | None:
    """(wall s, CPU s) a finished job's metrics.json records; None for a run without ``cost/`` keys."""
    try:
        payload = json.loads(path.read_text())
        return float(payload["cost/wall_s"]), float(payload["cost/cpu_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def metrics_complete(job_dir: Path) -> bool:
    """True when the job folder holds the metrics.json of a finished run."""
    return metrics_state(Path(job_dir) / METRICS_FILE)[0]


@dataclass
class JobRecord:
    """One job of a sweep: where it writes, what it is, what happened to it last time."""

    index: int
    dir: str  # relative to the sweep folder
    overrides: list[str]
    status: str = PENDING
    error: str | None = None
    identity: dict[str, Any] = field(default_factory=dict)


def write_status(sweep_dir: Path, records: Sequence[JobRecord], extra: dict[str, Any] | None = None) -> Path:
    """``sweep.json``: the grid and each job's state, written atomically (a kill never truncates it)."""
    path = Path(sweep_dir) / STATUS_FILE
    payload = {**(extra or {}), "jobs": [asdict(r) for r in records]}
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(payload, indent=2, sort_keys=True, default=str) + "\n")
    os.replace(tmp, path)
    return path


def read_status(path: Path) -> list[JobRecord]:
    """The jobs of a ``sweep.json``; ValueError names the file when it is not one."""
    try:
        payload = json.loads(Path(path).read_text())
        return [JobRecord(**job) for job in payload["jobs"]]
    except (json.JSONDecodeError, KeyError, TypeError) as err:
        raise ValueError(f"{path}: not a loki_exp sweep status file ({err})") from err


def current_states(sweep_dir: Path, records: Iterable[JobRecord]) -> list[tuple[JobRecord, str, str]]:
    """Each job with its state on disk now: complete, failed (last launch raised) or pending."""
    out = []
    for record in records:
        complete, reason = metrics_state(Path(sweep_dir) / record.dir / METRICS_FILE)
        if complete:
            out.append((record, COMPLETE, ""))
        elif record.status == FAILED:
            out.append((record, FAILED, record.error or reason))
        else:
            out.append((record, PENDING, reason))
    return out


def failure_message(sweep_dir: Path, failed: Sequence[JobRecord], total: int) -> str:
    """The sweep's closing error: every failed job with its error, and how to retry only those."""
    lines = [f"{len(failed)} of {total} jobs of the sweep in {sweep_dir} failed:"]
    for record in failed:
        lines.append(f"  #{record.index} {' '.join(record.overrides)}  ->  {record.dir}: {record.error}")
    lines.append("The other jobs ran. Retry only the failed ones with the same command plus "
                 f"hydra.sweep.dir={sweep_dir} hydra.sweeper.resume=true")
    return "\n".join(lines)


def describe_error(error: BaseException) -> str:
    """One line for a job's exception (type and message, first line)."""
    text = str(error).strip().splitlines()
    return f"{type(error).__name__}: {text[0]}" if text else type(error).__name__


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m loki_exp.sweep", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    status = sub.add_parser("status", help="each job's state on disk (exit 1 unless all are complete)")
    status.add_argument("sweep_dir", type=Path)
    args = parser.parse_args(argv)
    path = args.sweep_dir / STATUS_FILE
    if not path.is_file():
        print(f"error: {path} not found (not a sweep folder of the resumable sweeper)", file=sys.stderr)
        return 2
    states = current_states(args.sweep_dir, read_status(path))
    costs = []
    for record, state, detail in states:
        cost = job_cost(args.sweep_dir / record.dir / METRICS_FILE) if state == COMPLETE else None
        costs += [cost] if cost else []
        spent = f"  {cost[0] / 60:.1f} min wall, {cost[1] / 60:.1f} min CPU" if cost else ""
        print(f"{state:9s} #{record.index:<3d} {record.dir}" + (f"  ({detail})" if state != COMPLETE else spent))
    done = sum(state == COMPLETE for _, state, _ in states)
    print(f"{done} of {len(states)} jobs complete")
    if costs:
        wall, cpu = (sum(c[i] for c in costs) / 3600 for i in (0, 1))
        print(f"cost of the {len(costs)} complete jobs that record it: {wall:.2f} h wall (one after the other), "
              f"{cpu:.2f} h CPU")
    return 0 if done == len(states) else 1


if __name__ == "__main__":
    sys.exit(main())
