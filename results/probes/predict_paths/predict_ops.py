"""Every aten call of one LOKI ``predict`` (one 20-agent scene, N = 20, one thread), timed where it
is dispatched, as ``benchmarks/op_times.py`` does for a training step.

    python results/probes/predict_paths/predict_ops.py [KEY=VALUE ...]   # model overrides

Under ``torch.inference_mode`` ``linear`` and ``gru_cell`` are single calls, so their rows hold
the matmuls.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "benchmarks"))

from flops import Bench  # noqa: E402
from op_times import OpTimes, report  # noqa: E402

torch.set_num_threads(1)
bench = Bench("ours_ic_sg", argparse.Namespace(batch_size=1, agents=20, samples=20, overrides=sys.argv[1:]))
for _ in range(3):  # warm-up
    bench.predict()
times = OpTimes()
with times:
    bench.predict()
report("predict", times, 12)
