"""Two cores for LOKI training: two threads in one process, or two one-thread processes side by side.

    python benchmarks/two_cores.py                        # ours_ic_sg, 32 scenes x 20 agents, 3 rounds
    python benchmarks/two_cores.py --experiment pecnet --seconds 5

Each round runs three set-ups one after the other, so that they see the same machine load:

* ``one thread``: one process, one torch thread, the reference every ratio is taken against;
* ``two threads``: one process, two torch threads (what a single run gets with ``threads=2``);
* ``side by side``: two one-thread processes released together by a barrier, each timing its own
  steps; their throughputs are summed. This is how the sweeps use two cores (``threads: 1`` per
  job, two jobs at once).

A step is the training step of ``benchmarks/flops.py`` (``loss`` + backward + Adam on a batch of
``--batch-size`` scenes x ``--agents`` agents), timed for ``--seconds`` after two warm-up steps, in a
fresh (spawned) process each time. Throughput is scenes per second. It prints each round's two
ratios to the one-thread throughput, and their medians over the rounds.

Why both: a LOKI step is ~15,000 aten calls on tensors of a few hundred rows (``op_times.py``).
Threads split the matmuls but not the per-call work, so one run gains less from a second thread
than a second run does from a second core (the side-by-side ratio shows what memory bandwidth and
the shared cache take from two processes).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from flops import add_overrides_argument  # noqa: E402  (the workers are spawned: they set their own threads)

SETUPS: dict[str, tuple[int, int]] = {  # name -> (processes, torch threads per process)
    "one thread": (1, 1),
    "two threads": (1, 2),
    "side by side": (2, 1),
}


def time_steps(args: argparse.Namespace, threads: int, barrier, results) -> None:
    """One process: build the benchmark, warm up, wait for the others, then time steps for ``args.seconds``."""
    import torch

    from flops import Bench

    torch.set_num_threads(threads)
    bench = Bench(args.experiment, args)
    for _ in range(2):
        bench.train_step()
    barrier.wait()
    steps, start = 0, time.perf_counter()
    while steps < 3 or time.perf_counter() - start < args.seconds:
        bench.train_step()
        steps += 1
    results.put(args.batch_size * steps / (time.perf_counter() - start))


def throughput(args: argparse.Namespace, processes: int, threads: int) -> float:
    """Scenes per second of ``processes`` spawned processes of ``threads`` threads each, summed."""
    context = mp.get_context("spawn")
    barrier, results = context.Barrier(processes), context.Queue()
    workers = [context.Process(target=time_steps, args=(args, threads, barrier, results)) for _ in range(processes)]
    for worker in workers:
        worker.start()
    rates = [results.get(timeout=600) for _ in workers]
    for worker in workers:
        worker.join()
        if worker.exitcode:
            raise RuntimeError(f"a benchmark process exited with code {worker.exitcode}")
    return sum(rates)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", default="ours_ic_sg")
    parser.add_argument("--batch-size", type=int, default=32, help="scenes per training batch (paper: 32)")
    parser.add_argument("--agents", type=int, default=20, help="agents per scene")
    parser.add_argument("--seconds", type=float, default=8.0, help="timed seconds per set-up (min 3 steps)")
    parser.add_argument("--rounds", type=int, default=3)
    add_overrides_argument(parser)
    args = parser.parse_args()
    args.samples = 20  # flops.Bench's predict setting (not timed here)

    print(f"{args.experiment}: training throughput on two cores, {args.batch_size} scenes x {args.agents} agents "
          f"per step, {args.seconds:g} s per set-up, {args.rounds} round(s)")
    ratios: dict[str, list[float]] = {name: [] for name in SETUPS if name != "one thread"}
    for round_ in range(1, args.rounds + 1):
        rates = {name: throughput(args, *setup) for name, setup in SETUPS.items()}
        reference = rates["one thread"]
        parts = [f"{name} {rate:6.1f} scenes/s" for name, rate in rates.items()]
        for name in ratios:
            ratios[name].append(rates[name] / reference)
            parts[list(SETUPS).index(name)] += f" ({rates[name] / reference:4.2f} x)"
        print(f"  round {round_}: " + ";  ".join(parts))
    print("  median against one thread: " + ";  ".join(
        f"{name} {statistics.median(values):4.2f} x" for name, values in ratios.items()))


if __name__ == "__main__":
    main()
