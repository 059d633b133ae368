"""The notebooks run top to bottom (nbclient, a fresh kernel each) on tiny data, and none is
committed with outputs. Each notebook takes its data from an environment variable (LOKI_EXP_DATA,
LOKI_EXP_RUNS, LOKI_EXP_MODEL), which the kernel inherits from this process."""

from __future__ import annotations

import time
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from loki_fixtures import standard_root
from predict_support import finish_tiny_run

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
ALL = sorted(p.name for p in NOTEBOOKS.glob("*.ipynb"))
CELL_TIMEOUT_S = 120


def execute(name: str) -> tuple[nbformat.NotebookNode, float]:
    """The executed notebook (run from its own folder, as Jupyter does) and its wall time."""
    notebook = nbformat.read(NOTEBOOKS / name, as_version=4)
    start = time.perf_counter()
    NotebookClient(notebook, timeout=CELL_TIMEOUT_S, kernel_name="python3",
                   resources={"metadata": {"path": str(NOTEBOOKS)}}).execute()
    return notebook, time.perf_counter() - start


def outputs(notebook: nbformat.NotebookNode, mime: str) -> list[str]:
    return [out["data"][mime] for cell in notebook.cells if cell.cell_type == "code"
            for out in cell.get("outputs", []) if mime in out.get("data", {})]


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return standard_root(tmp_path_factory.mktemp("loki"))


@pytest.fixture()
def quiet_kernel(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> pytest.MonkeyPatch:
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    monkeypatch.setenv("LOKI_EXP_CACHE", str(tmp_path / "cache"))  # a notebook never writes the repo's cache
    return monkeypatch


def test_the_expected_notebooks_exist() -> None:
    assert ALL == ["explore_benchmark.ipynb", "predict.ipynb", "results.ipynb"]


@pytest.mark.parametrize("name", ALL)
def test_notebooks_are_committed_without_outputs(name: str) -> None:
    notebook = nbformat.read(NOTEBOOKS / name, as_version=4)
    nbformat.validate(notebook)
    for cell in notebook.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, f"{name}: strip the outputs before committing"


def test_explore_benchmark_runs_on_a_loki_format_folder(quiet_kernel: pytest.MonkeyPatch, tiny_data: Path) -> None:
    quiet_kernel.setenv("LOKI_EXP_DATA", str(tiny_data))
    notebook, seconds = execute("explore_benchmark.ipynb")
    assert any("Pedestrian" in text for text in outputs(notebook, "text/plain"))  # the class counts
    assert len(outputs(notebook, "image/png")) == 1
    assert seconds < CELL_TIMEOUT_S


def test_predict_notebook_forecasts_a_scenario_with_the_bundled_model(quiet_kernel: pytest.MonkeyPatch,
                                                                     tiny_data: Path) -> None:
    quiet_kernel.setenv("LOKI_EXP_DATA", str(tiny_data))
    quiet_kernel.delenv("LOKI_EXP_MODEL", raising=False)
    notebook, _ = execute("predict.ipynb")
    html = "\n".join(outputs(notebook, "text/html"))
    for track in ("car-a", "car-c", "car-e"):  # scenario_000's agents at its last frame, 44
        assert track in html
    assert "ped-b" not in html and "truck-d" not in html  # gone after frames 41 and 16
    assert "Bundled model `ours_ic_sg`" in "\n".join(outputs(notebook, "text/markdown"))
    assert len(outputs(notebook, "image/png")) == 2


def test_results_notebook_draws_the_tables_and_figures_of_a_runs_folder(quiet_kernel: pytest.MonkeyPatch,
                                                                       tmp_path: Path) -> None:
    finish_tiny_run(tmp_path / "runs" / "tiny")
    quiet_kernel.setenv("LOKI_EXP_RUNS", str(tmp_path / "runs"))
    quiet_kernel.setenv("LOKI_EXP_TABLES_OUT", str(tmp_path / "tables"))
    notebook, _ = execute("results.ipynb")
    markdown = "\n".join(outputs(notebook, "text/markdown"))
    assert "table2_n1" in markdown and "tiny_a" in markdown
    assert "tiny_a" in "\n".join(outputs(notebook, "text/html"))  # the runs and Table 2 DataFrames
    assert any((tmp_path / "tables").rglob("*.md"))
    assert outputs(notebook, "image/png")  # the tiny model has intention heads: horizon and confusion figures


@pytest.mark.slow
@pytest.mark.parametrize("name", ["explore_benchmark.ipynb", "predict.ipynb"])
def test_notebooks_run_with_their_defaults(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Defaults: the benchmark's tiny preset under the repo's .cache (generated on first use)."""
    for variable in ("LOKI_EXP_DATA", "LOKI_EXP_MODEL", "LOKI_EXP_CACHE"):
        monkeypatch.delenv(variable, raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    notebook, _ = execute(name)
    assert outputs(notebook, "image/png")
