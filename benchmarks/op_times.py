"""Where a LOKI training step's time goes, op by op: forward, backward and Adam apart (issue 13).

    python benchmarks/op_times.py                 # ours_ic_sg, one thread, 32 scenes x 20 agents
    python benchmarks/op_times.py --rows 20 --experiment ours

Every aten call of one training step (after warm-up steps) is timed where it is dispatched
(``TorchDispatchMode``), so each phase gets its call count, the summed kernel time of its ops and
the top ops by time; the matmuls (``mm``/``addmm``) are also grouped by shape with their GFLOP/s,
next to a 512x512 fp32 matmul peak timed in the same process. Why not ``torch.profiler`` alone: on
this CPU it charged the backward's elementwise ops ~10x their time (the attention's ``mul`` 0.8 ms
a call in the profile, 0.08 ms when timed here and alone), so a profile pointed at the wrong ops.
Timing each call adds a few microseconds to it: read the phases' shares and the top ops, not the
sum as a step time (``benchmarks/flops.py`` gives that).
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
from pathlib import Path

import torch
from torch.utils._python_dispatch import TorchDispatchMode

sys.path.insert(0, str(Path(__file__).resolve().parent))

from flops import Bench, add_overrides_argument, matmul_peak  # noqa: E402

MATMULS = {"mm.default": (0, 1), "addmm.default": (1, 2)}  # op -> (left, right) argument positions


class OpTimes(TorchDispatchMode):
    """Summed wall time and calls per aten op, and per matmul shape its time and FLOPs."""

    def __init__(self) -> None:
        super().__init__()
        self.seconds: collections.Counter[str] = collections.Counter()
        self.calls: collections.Counter[str] = collections.Counter()
        self.matmul_seconds: collections.Counter[str] = collections.Counter()
        self.matmul_flops: collections.Counter[str] = collections.Counter()
        self.matmul_calls: collections.Counter[str] = collections.Counter()

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        start = time.perf_counter()
        out = func(*args, **(kwargs or {}))
        spent = time.perf_counter() - start
        name = func.__name__
        self.seconds[name] += spent
        self.calls[name] += 1
        if name in MATMULS:
            left, right = (args[i] for i in MATMULS[name])
            (m, k), n = left.shape, right.shape[1]
            shape = f"{name.split('.')[0]:<5} {m:5d} x {k:5d} @ {k:5d} x {n:5d}"
            self.matmul_seconds[shape] += spent
            self.matmul_flops[shape] += 2 * m * k * n
            self.matmul_calls[shape] += 1
        return out


def report(label: str, times: OpTimes, rows: int) -> None:
    total = sum(times.seconds.values())
    print(f"\n== {label}: {sum(times.calls.values())} aten calls, {1e3 * total:.1f} ms in them")
    for name, seconds in times.seconds.most_common(rows):
        print(f"  {name:<34} {times.calls[name]:6d} calls {1e3 * seconds:8.1f} ms {100 * seconds / total:5.1f} %")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", default="ours_ic_sg")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--batch-size", type=int, default=32)
    parser.add_argument("--agents", type=int, default=20)
    parser.add_argument("--warmup", type=int, default=5, help="training steps before the timed one")
    parser.add_argument("--rows", type=int, default=12, help="ops listed per phase, matmul shapes listed")
    add_overrides_argument(parser)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    bench = Bench(args.experiment, argparse.Namespace(batch_size=args.batch_size, agents=args.agents, samples=20,
                                                      overrides=args.overrides))
    for _ in range(args.warmup):
        bench.train_step()
    model, optimizer = bench.model, bench.optimizer
    model.train()
    optimizer.zero_grad()
    phases = {"forward (loss)": OpTimes(), "backward": OpTimes(), "Adam step": OpTimes()}
    forward, backward, adam = phases.values()
    with forward:
        loss = model.loss(bench.batch)["total"]
    with backward:
        loss.backward()
    with adam:
        optimizer.step()
    peak = matmul_peak(512, 1.0)
    print(f"{args.experiment}, {args.threads} thread(s), one training step of {args.batch_size} scenes x "
          f"{args.agents} agents; 512x512 matmul peak {peak / 1e9:.1f} GFLOP/s")
    for label, times in phases.items():
        report(label, times, args.rows)
    seconds = collections.Counter()
    flops = collections.Counter()
    calls = collections.Counter()
    for times in (forward, backward):
        seconds.update(times.matmul_seconds)
        flops.update(times.matmul_flops)
        calls.update(times.matmul_calls)
    total = sum(seconds.values())
    everything = sum(sum(t.seconds.values()) for t in phases.values())
    print(f"\n== matmuls: {sum(calls.values())} calls, {sum(flops.values()) / 1e9:.2f} GFLOP in {1e3 * total:.1f} ms "
          f"({100 * total / everything:.0f} % of the step's op time) = "
          f"{100 * sum(flops.values()) / total / peak:.0f} % of peak; by shape:")
    for shape, spent in seconds.most_common(args.rows):
        print(f"  {shape}  {calls[shape]:4d} calls {1e3 * spent:7.1f} ms  {100 * flops[shape] / spent / peak:5.1f} % of peak")


if __name__ == "__main__":
    main()
