"""Two cores for LOKI training: two threads in one process, or two one-thread processes side by side.

    python benchmarks/two_cores.py                        # ours_ic_sg, 32 scenes x 20 agents, 3 rounds
    python benchmarks/two_cores.py --experiment pecnet --seconds 5

Each round runs every set-up below one after the other, so that they see the same machine load:

* ``one thread``: one process, one torch thread, the reference every ratio is taken against;
* ``two threads``: one process, two torch threads (what a single run gets with ``threads=2``);
* ``side by side``: two one-thread processes released together by a barrier, each timing its own
  steps; their throughputs are summed. This is how the sweeps use two cores (``threads: 1`` per
  job, two jobs at once).
* ``data parallel``: two one-thread processes that share each step: each computes the loss and
  gradients of half the batch, the gradients are averaged over both (one ``all_reduce`` of a flat
  buffer over gloo, as DDP's single bucket does for LOKI's 5 MB of parameters, without DDP's
  overlap of the reduction with the backward), and each applies the same Adam step. Throughput is
  the full batch per shared step. This is what one run gets from ``trainer=ddp_cpu``.
* ``halves side by side``: two one-thread processes released together, each running its own steps
  on half the batch, with no reduction: the most ``data parallel`` can reach on this machine. It
  is below ``side by side`` because half a batch costs more than half a step (a step's per-call
  work does not shrink with its rows), and what ``data parallel`` falls short of it is the
  reduction and the wait for the slower process.
* ``halves in threads``: one process, one torch thread, two Python threads that each run the loss
  and backward of half the batch on the shared model (gradients accumulate in place; aten ops
  release the GIL), then one Adam step: whether one process could use the second core without
  processes (not a run mode: the GIL holds the forward's Python).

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
import math
import multiprocessing as mp
import os
import statistics
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from flops import add_overrides_argument  # noqa: E402  (the workers are spawned: they set their own threads)


@dataclass(frozen=True)
class Setup:
    processes: int
    threads: int  # torch threads per process
    shared: bool = False  # the processes share each step (data parallel) instead of running their own
    halves_in_threads: bool = False  # two Python threads share each step, half the batch each
    half_batch: bool = False  # each process runs its own steps on half the batch (no reduction)


SETUPS: dict[str, Setup] = {
    "one thread": Setup(1, 1),
    "two threads": Setup(1, 2),
    "side by side": Setup(2, 1),
    "data parallel": Setup(2, 1, shared=True),
    "halves side by side": Setup(2, 1, half_batch=True),
    "halves in threads": Setup(1, 1, halves_in_threads=True),
}


def scenes_per_step(batch_size: int, setup: Setup) -> int:
    """The scenes one process puts in each of its steps: its share of the batch when the processes
    share a step or each run on half of it, else the whole batch."""
    return batch_size // setup.processes if setup.shared or setup.half_batch else batch_size


def time_steps(args: argparse.Namespace, setup: Setup, rank: int, store: str, barrier, results) -> None:
    """One process: build the benchmark, warm up, wait for the others, then time steps for
    ``args.seconds``; puts the scenes per second it accounts for (summed over the processes)."""
    import torch
    import torch.distributed as dist

    from flops import Bench

    torch.set_num_threads(setup.threads)
    scenes = scenes_per_step(args.batch_size, setup)
    bench = Bench(args.experiment, argparse.Namespace(**{**vars(args), "batch_size": scenes}))
    step = bench.train_step
    if setup.shared:
        dist.init_process_group("gloo", init_method=f"file://{store}", rank=rank, world_size=setup.processes)
        step = partial(bench.train_step, before_update=average_gradients)
    if setup.halves_in_threads:
        from loki_exp.data.batch import collate_scenes

        middle = len(bench.scenes) // 2
        halves = [collate_scenes(part, **bench.radii) for part in (bench.scenes[:middle], bench.scenes[middle:])]
        step = partial(threaded_halves_step, bench, halves)
    warm_up = time.perf_counter()
    for _ in range(2):
        step()
    per_step = torch.tensor([(time.perf_counter() - warm_up) / 2])
    barrier.wait()
    if not setup.shared:
        steps, start = 0, time.perf_counter()
        while steps < 3 or time.perf_counter() - start < args.seconds:
            step()
            steps += 1
        results.put(scenes * steps / (time.perf_counter() - start))
        return
    # Shared steps: every process makes the same number (a collective each), from the slower warm-up.
    dist.all_reduce(per_step, op=dist.ReduceOp.MAX)
    steps = max(3, math.ceil(args.seconds / float(per_step)))
    start = time.perf_counter()
    for _ in range(steps):
        step()
    longest = torch.tensor([time.perf_counter() - start])  # the slowest process's time is the run's
    dist.all_reduce(longest, op=dist.ReduceOp.MAX)
    dist.destroy_process_group()
    results.put(args.batch_size * steps / float(longest) if rank == 0 else 0.0)


def threaded_halves_step(bench, halves) -> None:
    """One training step as two Python threads, each the loss (halved) and backward of one of the
    two ``halves`` (batches) on the shared model, then Adam: the gradient is the mean of the halves'."""
    bench.model.train()
    bench.optimizer.zero_grad()
    backward = lambda batch: (bench.model.loss(batch)["total"] / 2).backward()
    workers = [threading.Thread(target=backward, args=(half,)) for half in halves]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join()
    bench.optimizer.step()


def average_gradients(model) -> None:
    """Every process's gradients replaced by their mean over the processes: one flat buffer, one
    ``all_reduce`` (DDP's reduction of a single bucket)."""
    import torch.distributed as dist
    from torch.nn.utils import parameters_to_vector, vector_to_parameters

    grads = [p.grad for p in model.parameters() if p.grad is not None]
    flat = parameters_to_vector(grads)
    dist.all_reduce(flat)
    vector_to_parameters(flat / dist.get_world_size(), grads)


def throughput(args: argparse.Namespace, setup: Setup) -> float:
    """Scenes per second of ``setup``'s spawned processes, summed."""
    context = mp.get_context("spawn")
    barrier, results = context.Barrier(setup.processes), context.Queue()
    store = tempfile.NamedTemporaryFile(prefix="two_cores_", delete=False).name
    os.unlink(store)  # gloo's file store creates it
    workers = [context.Process(target=time_steps, args=(args, setup, rank, store, barrier, results))
               for rank in range(setup.processes)]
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
        rates = {name: throughput(args, setup) for name, setup in SETUPS.items()}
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
