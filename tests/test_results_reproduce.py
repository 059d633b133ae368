"""``make tables`` on a committed runs tree reproduces the committed tables byte for byte.

Two trees: ``tests/data/results_tree`` (hand-made runs from ``results_fixture.build_tree``: two
sweeps, a failed job, an older run, the reference row) and, once the lead commits it, the
repository's ``results/`` (``results/runs`` -> ``results/tables``, ``results/runs.csv``). Figures are
checked for presence only (PNG bytes depend on the matplotlib build). After a deliberate change of
the tables, regenerate with ``make tables RUNS=tests/data/results_tree/runs OUT=tests/data/results_tree``.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from loki_exp.results.__main__ import main
from loki_exp.results.export import export_sweep

REPO = Path(__file__).resolve().parents[1]
TREES = {"fixture": REPO / "tests" / "data" / "results_tree", "committed-results": REPO / "results"}


def tabulated(root: Path) -> list[str]:
    """The byte-compared outputs under a results folder: tables/* and runs.csv."""
    files = sorted(p.relative_to(root).as_posix() for p in (root / "tables").glob("*") if p.is_file())
    return files + (["runs.csv"] if (root / "runs.csv").is_file() else [])


def make_tables(runs: Path, out: Path) -> None:
    if shutil.which("make"):
        subprocess.run(["make", "-s", "tables", f"RUNS={runs}", f"OUT={out}", f"PY={sys.executable}"],
                       cwd=REPO, check=True, stdout=subprocess.DEVNULL)
    else:
        assert main([str(runs), "--out", str(out)]) == 0


@pytest.mark.parametrize("tree", TREES.values(), ids=TREES.keys())
def test_make_tables_reproduces_the_committed_tables(tree: Path, tmp_path: Path) -> None:
    if not (tree / "runs").is_dir():
        pytest.skip(f"{tree}/runs is not committed yet")
    committed = tabulated(tree)
    assert committed, f"{tree} has runs but no tables: run make tables"
    make_tables(tree / "runs", tmp_path)
    assert tabulated(tmp_path) == committed
    for name in committed:
        assert (tmp_path / name).read_bytes() == (tree / name).read_bytes(), f"{name} differs from {tree / name}"
    assert any((tmp_path / "figures").glob("*.png"))


def test_the_fixture_marks_its_failed_job_and_reference_row() -> None:
    table = (TREES["fixture"] / "tables" / "table3_n20.md").read_text()
    assert "Constant velocity (reference)" in table
    assert "- missing: Ours + IC + SG, seed 3 (failed: RuntimeError: loss is NaN)" in table


def test_export_copies_only_metrics_overrides_and_the_grid(tmp_path: Path) -> None:
    sweep = tmp_path / "multirun" / "table2_3" / "2026-01-01_00-00-00"
    for job in ("+experiment=cv,seed=1", "+experiment=ours,seed=1"):
        (sweep / job / ".hydra").mkdir(parents=True)
        (sweep / job / ".hydra" / "overrides.yaml").write_text("- seed=1\n")
        (sweep / job / ".hydra" / "config.yaml").write_text("seed: 1\n")
        (sweep / job / "checkpoints").mkdir()
        (sweep / job / "checkpoints" / "best.ckpt").write_bytes(b"weights")
    (sweep / "+experiment=cv,seed=1" / "metrics.json").write_text("{}")
    (sweep / "sweep.json").write_text('{"config_name": "table2_3", "jobs": []}')
    dest = tmp_path / "results" / "runs"
    (dest / "table2_3" / sweep.name / "stale").mkdir(parents=True)
    target = export_sweep(sweep, dest)
    assert target == dest / "table2_3" / sweep.name
    copied = sorted(p.relative_to(target).as_posix() for p in target.rglob("*") if p.is_file())
    assert copied == ["+experiment=cv,seed=1/.hydra/overrides.yaml", "+experiment=cv,seed=1/metrics.json",
                      "+experiment=ours,seed=1/.hydra/overrides.yaml", "sweep.json"]
