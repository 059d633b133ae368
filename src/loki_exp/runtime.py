"""Process settings a run makes before it trains: torch's thread count and glibc's allocator.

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
    return done


def configure(threads: int | None, allocator_cache_mb: int | None) -> None:
    """torch intra-op threads (None: torch's default) and the allocator (see the module docstring)."""
    if threads:
        torch.set_num_threads(int(threads))
    if allocator_cache_mb:
        keep_freed_memory(allocator_cache_mb)
