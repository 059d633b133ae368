"""loki_exp.runtime: the allocator setting removes the page faults of repeated large allocations."""

from __future__ import annotations

import subprocess
import sys

import pytest

from loki_exp import runtime

# Allocate and free 40 tensors of 16 MB and growing (what the steps of a recurrent decoder do with
# their edge tensors as the radius graph changes) and print the minor page faults that took.
CHURN = """
import resource, sys, torch
from loki_exp import runtime
if sys.argv[1] == "cache":
    assert runtime.keep_freed_memory(1024)
torch.empty(4 << 20).fill_(1.0)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for i in range(40):
    torch.empty((4 << 20) + i * 65536).fill_(1.0)
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def faults(mode: str) -> int:
    done = subprocess.run([sys.executable, "-c", CHURN, mode], capture_output=True, text=True, check=True)
    return int(done.stdout.split()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_keeping_freed_memory_removes_the_page_faults_of_repeated_allocations() -> None:
    default, cached = faults("default"), faults("cache")
    # glibc maps each block bigger than the last one freed afresh: 4096+ pages, a fault each (~214 K
    # here); kept heap memory only faults in the growth (~35 K here).
    assert default > 40 * 2000
    assert cached < default / 3


def test_configure_sets_the_thread_count() -> None:
    before = runtime.torch.get_num_threads()
    try:
        runtime.configure(1, None)
        assert runtime.torch.get_num_threads() == 1
    finally:
        runtime.torch.set_num_threads(before)
