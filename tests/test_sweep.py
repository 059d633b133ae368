"""The resumable sweeper (``hydra/sweeper=resumable``, every file of ``sweeps/``): finished jobs are
skipped on resume, a failing job does not stop the others, the sweep exits non-zero naming it.

The fast tests drive a toy Hydra app (tests/sweep_app); the slow one a real two-job smoke sweep of
``python -m loki_exp``, killed after its first job and resumed.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from loki_exp.sweep import incomplete_reason, main as sweep_main, metrics_complete, read_status

REPO = Path(__file__).resolve().parents[1]
APP = REPO / "tests" / "sweep_app" / "app.py"


def run_app(sweep_dir: Path, *args: str, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(APP), f"hydra.sweep.dir={sweep_dir}", *args],
                          env={**os.environ, **env}, capture_output=True, text=True, timeout=120)


def launched(sweep_dir: Path) -> list[str]:
    return (sweep_dir / "launched.txt").read_text().split()


def test_a_failed_job_does_not_stop_the_others_and_is_named(tmp_path: Path) -> None:
    result = run_app(tmp_path, SWEEP_APP_FAIL="2")
    assert result.returncode != 0
    assert "1 of 3 jobs of the sweep" in result.stderr and "x=2: RuntimeError: job x=2 failed on purpose" in result.stderr
    assert launched(tmp_path) == ["1", "2", "3"]  # job 3 ran after job 2 failed
    assert metrics_complete(tmp_path / "x=1") and metrics_complete(tmp_path / "x=3")
    assert "failed on purpose" in (tmp_path / "x=2" / "error.txt").read_text()  # the traceback is kept
    status = {r.dir: (r.status, r.error) for r in read_status(tmp_path / "sweep.json")}
    assert status == {"x=1": ("complete", None), "x=2": ("failed", "RuntimeError: job x=2 failed on purpose"),
                      "x=3": ("complete", None)}
    assert sweep_main(["status", str(tmp_path)]) == 1
    retried = run_app(tmp_path, "hydra.sweeper.resume=true")  # the cause fixed: only the failed job runs
    assert retried.returncode == 0, retried.stderr
    assert launched(tmp_path) == ["1", "2", "3", "2"]
    assert sweep_main(["status", str(tmp_path)]) == 0


def test_without_resume_finished_jobs_run_again(tmp_path: Path) -> None:
    assert run_app(tmp_path).returncode == 0
    again = run_app(tmp_path)
    assert again.returncode == 0 and "add hydra.sweeper.resume=true to skip them" in again.stderr + again.stdout
    assert launched(tmp_path) == ["1", "2", "3"] * 2


def test_a_killed_sweep_resumes_without_rerunning_finished_jobs(tmp_path: Path) -> None:
    process = subprocess.Popen([sys.executable, str(APP), f"hydra.sweep.dir={tmp_path}"],
                               env={**os.environ, "SWEEP_APP_SLEEP": "2"}, start_new_session=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not ((tmp_path / "launched.txt").is_file() and launched(tmp_path) == ["1", "2"]):
            assert time.monotonic() < deadline and process.poll() is None, "job 2 never started"
            time.sleep(0.1)
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # the machine goes down while job 2 is in flight
        process.wait()
    first = (tmp_path / "x=1" / "metrics.json").stat().st_mtime_ns
    resumed = run_app(tmp_path, "hydra.sweeper.resume=true")
    assert resumed.returncode == 0, resumed.stderr
    assert launched(tmp_path) == ["1", "2", "2", "3"]  # job 1 not rerun; the job in flight is the only loss
    assert (tmp_path / "x=1" / "metrics.json").stat().st_mtime_ns == first
    assert [r.status for r in read_status(tmp_path / "sweep.json")] == ["skipped", "complete", "complete"]


def test_record_only_writes_the_grid_of_jobs_copied_in_and_launches_nothing(tmp_path: Path) -> None:
    """Jobs of one grid run as two sweeps in two folders, the second's copied into the first:
    record_only lists the whole grid in the first's sweep.json, the copied job complete."""
    assert run_app(tmp_path / "a", "x=1").returncode == 0
    assert run_app(tmp_path / "b", "x=3").returncode == 0
    (tmp_path / "b" / "x=3").rename(tmp_path / "a" / "x=3")
    recorded = run_app(tmp_path / "a", "hydra.sweeper.record_only=true")
    assert recorded.returncode == 0, recorded.stderr
    assert "3 jobs recorded, 2 complete, 1 not (record_only: nothing launched)" in recorded.stderr + recorded.stdout
    assert launched(tmp_path / "a") == ["1"] and not (tmp_path / "a" / "x=2").exists()
    status = {r.dir: r.status for r in read_status(tmp_path / "a" / "sweep.json")}
    assert status == {"x=1": "skipped", "x=2": "pending", "x=3": "skipped"}
    assert sweep_main(["status", str(tmp_path / "a")]) == 1  # x=2 still to run


def test_resume_refuses_job_folders_numbered_by_launch_order(tmp_path: Path) -> None:
    result = run_app(tmp_path, "hydra.sweeper.resume=true", "hydra.sweep.subdir=${hydra.job.num}")
    assert result.returncode != 0 and "depends on the job number" in result.stderr


def test_completeness_needs_the_test_keys_of_every_configured_n() -> None:
    identity = {"experiment": "e", "model": "m", "data": "d", "seed": 1, "protocol": "per_agent"}
    config = {"system": {"num_samples": [1, 20]}}
    assert incomplete_reason({**identity, "config": config, "test/N1/count/all": 3, "test/N20/count/all": 3}) is None
    assert "test/N20/count/all" in incomplete_reason({**identity, "config": config, "test/N1/count/all": 3})
    assert incomplete_reason({**identity, "config": {**config, "test": False}}) is None  # test=false: fit is all
    assert "identity" in incomplete_reason({"config": config})


@pytest.mark.slow
def test_smoke_sweep_killed_after_its_first_job_resumes_without_rerunning_it(tmp_path: Path) -> None:
    """Two real jobs (the cv reference, then the full model) of sweeps/table2_3.yaml at profile=smoke."""
    sweep = tmp_path / "sweep"
    command = [sys.executable, "-m", "loki_exp", "-m", "--config-dir", str(REPO / "sweeps"), "--config-name",
               "table2_3", "profile=smoke", "+experiment=cv,ours_ic_sg", f"hydra.sweep.dir={sweep}"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    process = subprocess.Popen(command, cwd=REPO, env=env, start_new_session=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    first = second = None
    try:
        deadline = time.monotonic() + 600
        while first is None or not metrics_complete(first):
            assert time.monotonic() < deadline and process.poll() is None, "the first job never finished"
            jobs = sorted(p for p in sweep.glob("+experiment=*") if p.is_dir()) if sweep.is_dir() else []
            first = next((p for p in jobs if "cv" in p.name), None)
            time.sleep(0.2)
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    stamp = (first / "metrics.json").stat().st_mtime_ns
    resumed = subprocess.run(command + ["hydra.sweeper.resume=true"], cwd=REPO, env=env, capture_output=True,
                             text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert "resume: skipping #0" in resumed.stderr + resumed.stdout
    assert (first / "metrics.json").stat().st_mtime_ns == stamp  # not rerun
    second = next(p for p in sweep.glob("+experiment=ours_ic_sg*"))
    assert metrics_complete(second)
    assert [r.status for r in read_status(sweep / "sweep.json")] == ["skipped", "complete"]
    payload = json.loads((second / "metrics.json").read_text())
    assert payload["experiment"] == "ours_ic_sg" and payload["test/N20/count/all"] > 0
    # the finished full-model run also gives the qualitative figure (its checkpoint, its config)
    from loki_exp.results.qualitative import main as qualitative_main

    figure = tmp_path / "qualitative.png"
    assert qualitative_main([str(second), "--out", str(figure), "--scenes", "2"]) == 0
    assert figure.stat().st_size > 10_000


def test_parallel_jobs_through_joblib_fail_and_resume_the_same_way(tmp_path: Path) -> None:
    parallel = ("hydra/launcher=joblib", "hydra.launcher.n_jobs=2")
    failed = run_app(tmp_path, *parallel, SWEEP_APP_FAIL="2")
    assert failed.returncode != 0 and "x=2: RuntimeError: job x=2 failed on purpose" in failed.stderr
    assert sorted(launched(tmp_path)) == ["1", "2", "3"]
    resumed = run_app(tmp_path, *parallel, "hydra.sweeper.resume=true")
    assert resumed.returncode == 0, resumed.stderr
    assert sorted(launched(tmp_path)) == ["1", "2", "2", "3"]


def test_status_sums_the_cost_the_finished_jobs_record(tmp_path: Path, capsys) -> None:
    """Two finished jobs recording 30 + 60 min wall and 20 + 40 min CPU, one older run without cost
    keys (not counted), one pending job."""
    from loki_exp.sweep import JobRecord, write_status
    records = [JobRecord(index=i, dir=f"job{i}", overrides=[f"x={i}"]) for i in range(4)]
    write_status(tmp_path, records)
    payload = {"experiment": "e", "model": "m", "data": "synth", "seed": 1, "protocol": "per_agent",
               "config": {"test": False}}
    for i, cost in enumerate(({"cost/wall_s": 1800.0, "cost/cpu_s": 1200.0}, {"cost/wall_s": 3600.0, "cost/cpu_s": 2400.0},
                              {})):
        (tmp_path / f"job{i}").mkdir()
        (tmp_path / f"job{i}" / "metrics.json").write_text(json.dumps({**payload, **cost}))
    assert sweep_main(["status", str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "complete  #0   job0  30.0 min wall, 20.0 min CPU" in out
    assert "3 of 4 jobs complete" in out
    assert "cost of the 2 complete jobs that record it: 1.50 h wall (one after the other), 1.00 h CPU" in out
