"""What every small ``python -m loki_exp.<tool>`` command does around its work, in one place.

A user's mistake (a wrong path, a folder that is not a run, a bad setting) is one ``error:`` line on
stderr and exit code 2, not a traceback; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Callable

import pandas as pd

LOG_FORMAT = "[%(levelname)s] %(name)s: %(message)s"


def run_command(action: Callable[[], None], level: int = logging.INFO) -> int:
    """Configure logging, run ``action``; 0 on success, 2 (after one ``error:`` line) on bad input."""
    logging.basicConfig(level=level, format=LOG_FORMAT)
    try:
        action()
    except (FileNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


def print_table(table: pd.DataFrame, out: Path | None = None) -> None:
    """A result table as Markdown on stdout (3 decimals) and, with ``out``, also as CSV."""
    print(table.to_markdown(index=False, floatfmt=".3f"))
    if out:
        table.to_csv(out, index=False)
