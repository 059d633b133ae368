"""``python -m loki_exp.data stats --root DIR``: describe a LOKI-format folder.

Prints the paper's Table 1 row, its label-count table, and the staleness of action labels held
between annotated frames at the annotation-frequency study's rates. A malformed file ends the command with
exit status 2 and the reader's message (file, line, what was expected) on stderr.
"""

from __future__ import annotations

import argparse
import logging
import sys

import pandas as pd

from loki_exp.data.errors import DataFormatError
from loki_exp.data.stats import dataset_stats


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m loki_exp.data", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    stats = commands.add_parser("stats", help="Table 1 row and label counts of a LOKI-format folder")
    stats.add_argument("--root", required=True, help="folder of scenario_NNN sub-folders")
    stats.add_argument("-v", "--verbose", action="store_true", help="log what the reader counts and drops")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(message)s")
    try:
        result = dataset_stats(args.root)
    except DataFormatError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    with pd.option_context("display.max_rows", None, "display.width", 200):
        print("Table 1 row")
        print(result.table1.to_string(index=False))
        print()
        print("Label counts")
        print(result.labels.to_string(index=False))
        print()
        print("Action labels held between annotated frames (share of labelled frames whose held label is stale)")
        print(result.staleness.to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
