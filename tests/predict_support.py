"""Shared by test_predict.py and test_notebooks.py: a finished tiny run.

The run trains ``tests/conf``'s TinyModel on random scenes (seconds), through the real entry point,
so it has what any run folder has: ``.hydra/``, checkpoints and a metrics.json with test keys.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from loki_exp.__main__ import main as hydra_main

TEST_CONF = Path(__file__).resolve().parent / "conf"
TINY_RUN_OVERRIDES = ("+experiment=tiny_a", "trainer.max_epochs=1")


def finish_tiny_run(run_dir: Path) -> Path:
    """``python -m loki_exp +experiment=tiny_a trainer.max_epochs=1`` into ``run_dir``, in this process."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(sys, "argv", ["loki_exp", f"hydra.searchpath=[file://{TEST_CONF}]", *TINY_RUN_OVERRIDES,
                                    f"hydra.run.dir={run_dir}"])
        hydra_main()
    return run_dir
