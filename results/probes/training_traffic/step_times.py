"""``python results/probes/training_traffic/step_times.py RUN [RUN ...]``: the median wall seconds
between logged training steps of each run (its TensorBoard events), so that two main jobs' step
costs can be compared apart from their start-up, validation and test."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

TAG = "train/loss/total_step"


def step_seconds(run_dir: Path) -> np.ndarray:
    """Seconds per step between consecutive logged ``TAG`` values of the run's event files."""
    for events in sorted(run_dir.glob("tensorboard/**/events.out*")):
        accumulator = EventAccumulator(str(events))
        accumulator.Reload()
        if TAG in accumulator.Tags()["scalars"]:
            logged = accumulator.Scalars(TAG)
            wall = np.array([e.wall_time for e in logged])
            step = np.array([e.step for e in logged])
            return np.diff(wall) / np.maximum(np.diff(step), 1)
    raise FileNotFoundError(f"{run_dir}: no TensorBoard events with {TAG!r}")


def main(argv: list[str]) -> int:
    for run in map(Path, argv):
        seconds = step_seconds(run)
        low, high = np.percentile(seconds, [10, 90])
        print(f"{run}: median {np.median(seconds):.3f} s a step (p10 {low:.3f}, p90 {high:.3f}), {seconds.size} intervals")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
