"""What every small ``python -m loki_exp.<tool>`` command does around its work, in one place.

A user's mistake (a wrong path, a folder that is not a run, a bad setting) is one ``error:`` line on
stderr and exit code 2, not a traceback; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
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


#: Splits a trained run can be scored on: its own test and validation splits, and the test split of
#: another simulation of its preset (``heldout``) or of a traffic draw on its networks (``heldout_traffic``).
STAGES = ("test", "val", "heldout", "heldout_traffic")


def run_parser(prog: str, doc: str, run_help: str = "a trained run's folder (with .hydra/ and checkpoints/)",
               default_stage: str = "test", stage_help: str | None = None) -> argparse.ArgumentParser:
    """The arguments of a tool that scores a trained run's checkpoint: RUN_DIR, --stage, --ckpt;
    the tool adds its own, then :func:`add_out`."""
    parser = argparse.ArgumentParser(prog=prog, description=doc.splitlines()[0])
    parser.add_argument("run_dir", type=Path, help=run_help)
    parser.add_argument("--stage", choices=(*STAGES, "train"), default=default_stage,
                        help=stage_help or "split to score (heldout: a fresh simulation of the embedded benchmark; "
                                           "heldout_traffic: fresh traffic on the run's own networks)")
    parser.add_argument("--heldout-seed", type=int, default=1,
                        help="simulation (heldout) or traffic-draw (heldout_traffic) seed (default 1)")
    parser.add_argument("--ckpt", default="best", help="best (default), last, or a checkpoint path")
    return parser


def add_set(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """``--set KEY=VALUE`` (repeatable): a config change before the run is rebuilt, for ``evaluate``
    and the diagnosis tools (a test-time setting such as the persistence bias, measured without
    retraining)."""
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="change a config value of the run before rebuilding it (repeatable), "
                             "e.g. model.vehicle_persistence_bias=0")
    return parser


def add_out(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """``--out FILE``: the table also as CSV (:func:`print_table`)."""
    parser.add_argument("--out", type=Path, default=None, help="also write the table as CSV")
    return parser


def print_table(table: pd.DataFrame, out: Path | None = None) -> None:
    """A result table as Markdown on stdout (3 decimals) and, with ``out``, also as CSV."""
    print(table.to_markdown(index=False, floatfmt=".3f"))
    if out:
        table.to_csv(out, index=False)
