"""Process settings a run makes before it trains: torch's thread count and glibc's allocator.

**Threads.** ``threads: auto`` (the default) gives torch the cores this process may run on, shared
among the jobs a Hydra launcher runs side by side (``hydra.launcher.n_jobs``), less the cores other
processes keep busy (their CPU time over :data:`BUSY_SAMPLE_S` at start, :func:`busy_cores`); at
least one. The 1-minute load average, read before, lags by a minute: the main job started just after
two evaluations had ended found a load of ~1 on an idle machine, ran on one thread, 16 min 37 s
instead of ~14 min, and (the thread count changes some float sums) not the committed numbers. Why: on this
project's 2-core machine a LOKI training step on two threads runs 1.37 x the one-thread speed when
the other core is free, and several times slower than one thread when it is busy (README "Speed").
``OMP_NUM_THREADS`` in the environment, or a number (``threads=1``), overrides the choice. The
thread count changes the order of some floating-point sums (a fixed-seed smoke run of ``ours_ic_sg``
on 2 threads against 1: 262 of 349 metrics.json keys bit-identical, the rest within 2.4e-7
relative), so a run records the count it used (``cost/threads`` in metrics.json).

**Allocator.** A training step allocates and frees many tensors of a few MB (edge features of the
radius graph, the goal decoder's 1024-wide activations). glibc serves blocks above its mmap
threshold (128 KB, raised dynamically up to 32 MB) with fresh ``mmap`` pages and gives freed heap
tops back to the kernel above its trim threshold, so every step touches new pages: the kernel zeroes
them, one minor page fault per 4 KB. Measured on this project's 2-core machine (another two
trainings running; ``/usr/bin/time``, ``+experiment=ours_ic_sg epochs=2 test=false``): glibc's
defaults 18.0 M minor faults, 45.8 s system time, 212 s wall; with a 1 GiB mmap threshold and a
2 GiB trim threshold 1.7 M faults, 9.7 s system time, 170 s wall, at a peak resident memory of
3.4 GB instead of 2.6 GB (freed blocks are kept for reuse). The numbers a run computes do not
change: only where memory comes from does. ``allocator_cache_mb: null`` keeps glibc's defaults;
on a C library other than glibc it is ignored with a log line.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import os
from typing import Mapping

import psutil
import torch

log = logging.getLogger(__name__)

#: mallopt parameter numbers (glibc's malloc.h).
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3


def keep_freed_memory(cache_mb: int) -> bool:
    """glibc: serve blocks up to ``cache_mb`` MB from the heap and keep up to 2 x that freed at its top
    (``mallopt``); False (and a log line) where that is not possible."""
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        log.info("allocator_cache_mb: no glibc mallopt in %s; allocator left as it is", name)
        return False
    size = int(cache_mb) << 20
    done = bool(mallopt(M_MMAP_THRESHOLD, size)) and bool(mallopt(M_TRIM_THRESHOLD, 2 * size))
    if not done:
        log.info("allocator_cache_mb=%s: mallopt refused the thresholds; allocator left as it is", cache_mb)
        return False
    # The same thresholds for the processes this one starts (trainer=ddp_cpu spawns its workers):
    # glibc reads them from the environment at start-up.
    os.environ.setdefault("MALLOC_MMAP_THRESHOLD_", str(size))
    os.environ.setdefault("MALLOC_TRIM_THRESHOLD_", str(2 * size))
    return True


def parallel_jobs(launcher: Mapping | None) -> int:
    """How many jobs ``launcher`` (a Hydra launcher config; None outside Hydra) runs at once: its
    ``n_jobs`` (joblib's -1 means one per core), 1 for launchers that run jobs one after another."""
    n_jobs = int((launcher or {}).get("n_jobs") or 1)
    return usable_cores() if n_jobs < 0 else n_jobs


def _usable_core_ids() -> set[int]:
    """The cores this process may run on (its CPU affinity, e.g. a container's or taskset's share)."""
    if hasattr(os, "sched_getaffinity"):
        return os.sched_getaffinity(0)
    return set(range(os.cpu_count() or 1))


def usable_cores() -> int:
    """How many cores this process may run on."""
    return len(_usable_core_ids())


#: Seconds over which :func:`busy_cores` measures the other processes' CPU use at a run's start.
BUSY_SAMPLE_S = 0.5


def busy_cores(interval: float = BUSY_SAMPLE_S) -> float:
    """How many of this process's usable cores other processes keep busy now: the summed busy
    fraction of those cores over ``interval`` seconds (this process sleeps meanwhile)."""
    usage = psutil.cpu_percent(interval=interval, percpu=True)
    return sum(usage[i] for i in _usable_core_ids() if i < len(usage)) / 100.0


def auto_threads(cores: int, jobs: int, load: float) -> int:
    """Threads for one of ``jobs`` side-by-side jobs on ``cores`` cores with ``load`` of them busy."""
    share = cores // max(1, jobs)
    free = cores - int(round(load))
    return max(1, min(share, free))


def resolve_threads(threads: int | str | None, launcher: Mapping | None = None) -> int | None:
    """The torch thread count a ``threads`` setting asks for; None to leave torch's default (the
    setting null, or ``auto`` with ``OMP_NUM_THREADS`` set)."""
    if threads is None:
        return None
    if threads == "auto":
        if os.environ.get("OMP_NUM_THREADS"):
            return None
        return auto_threads(usable_cores(), parallel_jobs(launcher), busy_cores())
    try:
        count = int(threads)
    except ValueError:
        count = 0
    if count < 1:
        raise ValueError(f"threads={threads!r}; expected a positive number, auto or null")
    return count


def configure(threads: int | str | None, allocator_cache_mb: int | None,
              launcher: Mapping | None = None) -> int:
    """torch intra-op threads (:func:`resolve_threads`) and the allocator (see the module docstring);
    returns the thread count torch now uses."""
    count = resolve_threads(threads, launcher)
    if count is not None:
        torch.set_num_threads(count)
    log.info("torch threads: %d (threads=%s)", torch.get_num_threads(), threads)
    if allocator_cache_mb:
        keep_freed_memory(allocator_cache_mb)
    return torch.get_num_threads()
