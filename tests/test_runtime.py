"""loki_exp.runtime: the allocator setting removes the page faults of repeated large allocations, and
``threads: auto`` shares the free cores among side-by-side jobs."""

from __future__ import annotations

import os
import subprocess
import sys
import time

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


def glibc_defaults() -> dict[str, str]:
    """This environment without the allocator thresholds that an in-process run of the pipeline (an
    earlier test) exported for the processes it starts."""
    return {k: v for k, v in os.environ.items() if k not in ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_")}


def faults(mode: str) -> int:
    done = subprocess.run([sys.executable, "-c", CHURN, mode], capture_output=True, text=True, check=True,
                          env=glibc_defaults())
    return int(done.stdout.split()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_keeping_freed_memory_removes_the_page_faults_of_repeated_allocations() -> None:
    default, cached = faults("default"), faults("cache")
    # glibc maps each block bigger than the last one freed afresh: 4096+ pages, a fault each (~214 K
    # here); kept heap memory only faults in the growth (~35 K here).
    assert default > 40 * 2000
    assert cached < default / 3


# A process that set the allocator starts another (trainer=ddp_cpu spawns its workers) and prints
# the faults of the churn in that child, which sets nothing itself.
CHILD = """
import subprocess, sys
from loki_exp import runtime
assert runtime.keep_freed_memory(1024)
child = subprocess.run([sys.executable, "-c", sys.argv[1], "default"], capture_output=True, text=True, check=True)
print(child.stdout.split()[-1])
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_processes_started_after_the_allocator_setting_keep_freed_memory_too() -> None:
    done = subprocess.run([sys.executable, "-c", CHILD, CHURN], capture_output=True, text=True, check=True,
                          env=glibc_defaults())
    assert int(done.stdout.split()[-1]) < faults("default") / 3


@pytest.mark.parametrize(("cores", "jobs", "load", "expected"), [
    (2, 1, 0.1, 2),   # an idle 2-core machine: both cores
    (2, 1, 1.2, 1),   # the other core busy (another training): one
    (2, 2, 0.0, 1),   # two jobs side by side: one each
    (16, 2, 3.0, 8),  # a big machine, two jobs, some load: half the cores each
    (16, 1, 12.4, 4),  # ... one job with 12 cores busy: the 4 free ones
    (4, 1, 9.0, 1),   # overloaded: still one
])
def test_auto_threads_shares_the_free_cores(cores: int, jobs: int, load: float, expected: int) -> None:
    assert runtime.auto_threads(cores, jobs, load) == expected


def test_parallel_jobs_reads_the_launcher(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(runtime, "usable_cores", lambda: 6)
    assert runtime.parallel_jobs(None) == 1  # not under Hydra
    assert runtime.parallel_jobs({"_target_": "hydra._internal.core_plugins.basic_launcher.BasicLauncher"}) == 1
    assert runtime.parallel_jobs({"n_jobs": 2}) == 2
    assert runtime.parallel_jobs({"n_jobs": -1}) == 6  # joblib: one job per core


def test_resolve_threads(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(runtime, "usable_cores", lambda: 8)
    monkeypatch.setattr(runtime, "busy_cores", lambda: 2.0)
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert runtime.resolve_threads("auto") == 6
    assert runtime.resolve_threads("auto", {"n_jobs": 4}) == 2
    assert runtime.resolve_threads(3) == 3 and runtime.resolve_threads("3") == 3
    assert runtime.resolve_threads(None) is None
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert runtime.resolve_threads("auto") is None  # the environment's choice stands
    assert runtime.resolve_threads(2) == 2  # a number still wins
    for bad in ("many", 0, -1):
        with pytest.raises(ValueError, match="expected a positive number, auto or null"):
            runtime.resolve_threads(bad)


def test_busy_cores_sees_a_spinning_process_and_not_a_finished_one() -> None:
    idle = runtime.busy_cores(0.3)
    if idle > (os.cpu_count() or 1) - 0.7:  # other work holds (nearly) every core: one more process cannot show
        pytest.skip(f"{idle:.1f} of {os.cpu_count()} cores busy before the spinner starts")
    spinner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.3)  # it is running before the sample starts
        busy = runtime.busy_cores(0.5)
    finally:
        spinner.kill()
        spinner.wait()
    after = runtime.busy_cores(0.3)  # a load average would still count it for a minute
    assert busy - idle > 0.7 and busy - after > 0.7


def test_configure_sets_the_thread_count() -> None:
    before = runtime.torch.get_num_threads()
    try:
        assert runtime.configure(1, None) == 1
        assert runtime.torch.get_num_threads() == 1
        assert runtime.configure(2, None) == 2 == runtime.torch.get_num_threads()
    finally:
        runtime.torch.set_num_threads(before)
