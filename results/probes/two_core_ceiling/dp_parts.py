"""Where a data-parallel step's time goes: compute, the wait for the other process with the
gradient all_reduce, a second all_reduce alone (both processes arrive together), and Adam; two
one-thread processes, 16 synthetic scenes each, four pairings (no synchronisation, then the
reduction, twice).

    python results/probes/two_core_ceiling/dp_parts.py
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch
import torch.distributed as dist
import torch.multiprocessing as mp

ROOT = Path(__file__).resolve().parents[3]
sys.path[:0] = [str(ROOT / "benchmarks"), str(ROOT / "tests")]


def work(rank: int, store: str, mode: str, seconds: float) -> None:
    """One process: ~``seconds / 0.5`` steps; prints the mean of each part after two warm-up steps."""
    torch.set_num_threads(1)
    import flops
    import two_cores

    bench = flops.Bench("ours_ic_sg", argparse.Namespace(batch_size=16, agents=20, samples=20, overrides=[]))
    dist.init_process_group("gloo", init_method=f"file://{store}", rank=rank, world_size=2)
    parts: dict[str, list[float]] = {"compute": [], "wait+reduce": [], "reduce_only": [], "adam": [], "step": []}
    for i in range(int(seconds / 0.5)):
        t0 = time.perf_counter()
        bench.model.train()
        bench.optimizer.zero_grad()
        bench.model.loss(bench.batch)["total"].backward()
        t1 = time.perf_counter()
        if mode == "reduce":
            two_cores.average_gradients(bench.model)
        t2 = time.perf_counter()
        if mode == "reduce":
            two_cores.average_gradients(bench.model)  # right after the first: no wait left in it
        t3 = time.perf_counter()
        bench.optimizer.step()
        t4 = time.perf_counter()
        if i >= 2:
            for name, value in (("compute", t1 - t0), ("wait+reduce", t2 - t1), ("reduce_only", t3 - t2),
                                ("adam", t4 - t3), ("step", t4 - t0 - (t3 - t2))):
                parts[name].append(value)
    print(mode, rank, {k: round(1000 * statistics.mean(v), 1) for k, v in parts.items()},
          "mean step", round(1000 * statistics.mean(parts["step"]), 1), flush=True)
    dist.destroy_process_group()


if __name__ == "__main__":
    for mode in ("none", "reduce", "none", "reduce"):
        with tempfile.TemporaryDirectory() as folder:
            mp.spawn(work, args=(str(Path(folder) / "store"), mode, 8.0), nprocs=2)
