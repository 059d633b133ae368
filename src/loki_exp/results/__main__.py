"""``python -m loki_exp.results RUNS... --out DIR``: the paper's tables and figures from run folders.

RUNS are run folders, sweep folders (searched recursively for metrics.json and sweep.json) or
metrics.json files. Writes into DIR:

* ``tables/``: ``table2_n1`` and ``table3_n20`` (per category and method; at N = 20 every method under
  one protocol, the LOKI paper's per-agent best of N unless ``--protocol`` says otherwise), and
  ``table3_n20_own_protocols`` (each method under its own: S-GAN ``joint``, PECNet ``endpoint``), ``intention`` (accuracy and
  balanced accuracy), ``extra_metrics`` (miss rate, Brier-minFDE, KDE NLL), ``annotation_frequency``,
  ``ethucy``, ``claims`` (the paper's claims checked one by one), each as .md/.tex/.csv (a table the runs do not allow is not written);
* ``figures/``: ``annotation_frequency.png``, ``intention_horizon.png``, ``confusion_<experiment>.png``;
* ``runs.csv``: every run found (finished or not, with its status), every scalar metric.

The output depends only on the runs' files (names relative to RUNS, sorted), so the committed
``results/`` is reproduced byte for byte by ``make tables`` from ``results/runs``.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Sequence

import pandas as pd

from loki_exp.metric_keys import PROTOCOLS
from loki_exp.results import claims, figures, tables
from loki_exp.results.collect import RunFileError, load_runs

#: ``--protocol`` value for each method under its own best-of-N protocol.
OWN_PROTOCOLS = "own"
#: runs.csv leaves out the absolute folder (it changes with the checkout) and matrix-valued keys.
RUNS_CSV_DROP = ("run_dir",)


def write_runs_csv(runs: pd.DataFrame, path: Path) -> Path:
    scalar = [c for c in runs.columns if c not in RUNS_CSV_DROP
              and not runs[c].map(lambda v: isinstance(v, (list, dict))).any()]
    first = [c for c in ("run", "status", "experiment", "seed") if c in scalar]
    runs[first + sorted(c for c in scalar if c not in first)].to_csv(path, index=False)
    return path


def best_of_caption(protocol: str | None) -> str:
    """How a table's N > 1 figures pick each agent's sample."""
    return f"; best of N under the {protocol} protocol" if protocol else "; each method under its own protocol, named"


def trajectory_tables(runs: pd.DataFrame, out: Path, stage: str, protocol: str | None) -> list[Path]:
    """Tables 2 and 3 (Table 3 under ``protocol``, and again under each method's own protocol when
    that is another table), the intention table and the extra-metrics table (LOKI-format runs)."""
    table_runs = tables.table_runs(runs)
    if tables.complete(table_runs).empty:
        return []
    notes = tables.missing_notes(table_runs)
    n_multi = tables.max_samples(tables.complete(table_runs), stage)
    table3 = f"Table 3: minADE/minFDE (m), N = {n_multi}"
    versions = [(1, "table2_n1", "Table 2: ADE/FDE (m), N = 1", None), (n_multi, "table3_n20", table3, protocol)]
    if protocol is not None:
        versions.append((n_multi, "table3_n20_own_protocols", table3, None))
    written: list[Path] = []
    for n, name, title, version_protocol in versions:
        long = tables.trajectory_table(runs, n, stage, version_protocol)
        caption = f"{title}, {stage} split, mean ± std over seeds{best_of_caption(version_protocol) if n > 1 else ''}"
        written += tables.write_table(name, out, long, lambda pm, long=long: tables.trajectory_wide(long, pm),
                                      caption, notes)
    intention = tables.intention_table(runs, stage)
    if not intention.empty:
        caption = (f"Intention prediction (%), {stage} split, frame-wise accuracy and balanced accuracy "
                   "(mean of the per-class recalls) over the scored classes, mean ± std over seeds")
        written += tables.write_table("intention", out, intention, lambda pm: tables.intention_wide(intention, pm),
                                      caption, tables.missing_notes(tables.intention_runs(runs, stage)))
    extra = tables.extra_metrics_table(runs, stage)
    if not extra.empty:
        caption = (f"Extra metrics, N = {int(extra['N'].iloc[0])}, {stage} split: miss rate (minFDE > 2 m), "
                   "Brier-minFDE (minFDE + (1 - p)^2 of the selected sample), KDE NLL of the ground truth "
                   "under the samples; mean ± std over seeds")
        keys = [tables.metric_key(stage, int(extra["N"].iloc[0]), m, "all") for m in tables.EXTRA_METRICS]
        written += tables.write_table("extra_metrics", out, extra, lambda pm: tables.extra_wide(extra, pm), caption,
                                      notes + tables.absent_key_notes(table_runs, keys, "extra metrics"))
    return written


def claims_table(runs: pd.DataFrame, out: Path, stage: str, protocol: str | None) -> list[Path]:
    """The paper's claims checked on the LOKI-format runs (with the missing runs they need as notes)."""
    trajectory = tables.table_runs(runs)
    if tables.complete(trajectory).empty:
        return []
    table = claims.claims_table(runs, stage, tables.max_samples(tables.complete(trajectory), stage), protocol)
    oracle = runs[runs["experiment"] == claims.ORACLE]
    notes = tables.missing_notes(trajectory) + tables.missing_notes(
        oracle, lambda hz: f"oracle intentions at {hz} Hz", by="oracle_intention_hz")
    caption = (f"The paper's claims on these runs, {stage} split: our statistic per seed (methods paired by seed), "
               "mean ± std over seeds; 'yes'/'no': the paper's direction or not, by more than the std; "
               f"'within seed noise': |mean| <= std{best_of_caption(protocol)}")
    return tables.write_table("claims", out, table, lambda pm: claims.claims_wide(table, pm), caption, notes)


def make_all(run_paths: Sequence[Path], out: Path, protocol: str | None = tables.LOKI_PROTOCOL,
             stage: str = "test") -> list[Path]:
    """Every table and figure the runs allow; returns the files written. ``protocol``: how Table 3 and
    the claims pick each agent's best of N for every method (None: each method's own)."""
    runs = load_runs(run_paths)
    out.mkdir(parents=True, exist_ok=True)
    table_dir, figure_dir = out / "tables", out / "figures"
    written = [write_runs_csv(runs, out / "runs.csv")]
    written += trajectory_tables(runs, table_dir, stage, protocol)
    freq = tables.annotation_frequency_table(runs, stage)
    if not freq.empty:
        oracle = runs[runs["oracle_intention_hz"].notna()]
        notes = tables.missing_notes(oracle, lambda hz: f"oracle intentions at {hz} Hz", by="oracle_intention_hz")
        written += tables.write_table("annotation_frequency", table_dir, freq,
                                      lambda pm: tables.annotation_frequency_wide(freq, pm),
                                      "Oracle intentions at reduced annotation frequency: (min)ADE (m)", notes)
        written.append(figures.annotation_frequency_figure(freq, figure_dir / "annotation_frequency.png"))
    written += claims_table(runs, table_dir, stage, protocol)
    eth = tables.ethucy_table(runs, stage)
    written += tables.write_table("ethucy", table_dir, eth, lambda pm: eth,
                                  "ETH/UCY minADE20/minFDE20 (m): our reruns and published numbers, protocol named",
                                  tables.missing_notes(runs[runs["data"] == "ethucy"]))
    horizon = figures.horizon_figure(runs, figure_dir / "intention_horizon.png", stage)
    if horizon is not None:
        written.append(horizon)
        for experiment in tables.ordered_methods(tables.complete(tables.intention_runs(runs, stage))["experiment"]):
            written.append(figures.confusion_figure(runs, experiment, figure_dir / f"confusion_{experiment}.png", stage))
    return written


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m loki_exp.results", description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run or sweep folders, or metrics.json files")
    parser.add_argument("--out", type=Path, required=True, help="output folder for tables and figures")
    parser.add_argument("--protocol", choices=PROTOCOLS + (OWN_PROTOCOLS,), default=tables.LOKI_PROTOCOL,
                        help="the protocol every method's N > 1 numbers are scored under in Table 3 and the "
                             f"claims (default {tables.LOKI_PROTOCOL}, the LOKI paper's; {OWN_PROTOCOLS}: each run's own)")
    parser.add_argument("--stage", default="test", choices=("test", "val"))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="[%(levelname)s] %(name)s: %(message)s")
    try:
        written = make_all(args.runs, args.out, None if args.protocol == OWN_PROTOCOLS else args.protocol, args.stage)
    except (RunFileError, KeyError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for path in written:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
