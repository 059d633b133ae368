"""The paper's tables from the runs' DataFrame: mean ± std over seeds, in Markdown, LaTeX and CSV.

* Tables 2 and 3 (:func:`trajectory_table`): (min)ADE/FDE per category (rows) and method (columns)
  for N = 1 and N = 20 on the LOKI-format data; at N > 1 every method is scored under one protocol,
  ``protocol=`` (from the ``minADE_<p>`` keys; :data:`LOKI_PROTOCOL` for the paper's tables), or,
  with ``protocol=None``, each under its own, and the protocol is named in a row.
* The intention table (:func:`intention_table`): accuracy and balanced accuracy per agent type, of
  the most likely sample (N = 1, z = 0) and of the sample the ground truth selects (N = 20).
* The extra-metrics table (:func:`extra_metrics_table`): miss rate at 2 m, Brier-minFDE, KDE NLL.
* The annotation-frequency table (:func:`annotation_frequency_table`): oracle-intention runs.
* The ETH/UCY table (:func:`ethucy_table`): our reruns per split next to the published numbers.

Missing results are never averaged away: every table expects each of its methods to have the seeds
any of its runs has (:func:`expected_seeds`); a cell over fewer seeds says ``(n=2/3)``, a method with
no finished run says ``missing``, and the note under the table lists each missing run and why.
``-`` means not applicable (the metric is null or absent for that method, e.g. no intention head).
Metric keys a run does not have (older runs) read as absent, never as an error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import pandas as pd

from loki_exp.data import schema
from loki_exp.metric_keys import best_of_names, metric_key, sample_settings, setting, setting_samples
from loki_exp.results.collect import complete
from loki_exp.data.schema import ETHUCY_SPLITS
from loki_exp.results.published import PUBLISHED_ETHUCY

#: The LOKI paper's minADE-N / minFDE-N (§5.1: "the minimum ADE and FDE out of N future trajectories
#: predicted at test-time", per agent), under which its Table 3 compares every method. The baselines'
#: own protocols (S-GAN's best sample per scene, PECNet's sample chosen by its endpoint) are how their
#: papers scored ETH/UCY; scoring LOKI per agent and a baseline jointly would compare two metrics.
LOKI_PROTOCOL = "per_agent"

CATEGORY_LABELS: dict[str, str] = {
    "pedestrian": "Pedestrians", "vehicle": "Vehicles", "lane_change": "Lane Change", "turn": "Turn", "all": "All"}
AGENT_LABELS: dict[str, str] = {"vehicle": "Vehicles", "pedestrian": "Pedestrians"}
#: Column order of the paper's tables (the constant-velocity reference first); others follow alphabetically.
METHOD_ORDER: tuple[str, ...] = ("cv", "sgan", "stgcnn", "evolvegraph", "pecnet", "ours", "ours_ic", "ours_ic_sg")
METHOD_LABELS: dict[str, str] = {
    "cv": "Constant velocity (reference)",
    "sgan": "S-GAN", "stgcnn": "S-STGCNN", "evolvegraph": "EvolveGraph", "pecnet": "PECNet",
    "ours": "Ours", "ours_ic": "Ours + IC", "ours_ic_sg": "Ours + IC + SG",
}
#: What N = 1 and N = max mean for intentions (the CVAE's latent at 0; the sample closest to the truth).
INTENTION_SETTINGS: dict[str, str] = {"single": "N = 1: most likely sample (z = 0)",
                                      "multi": "N = {n}: sample selected by the ground truth"}
MISSING, NOT_APPLICABLE = "missing", "-"
#: The ETH/UCY sweep's experiments are the methods' names with this suffix (``sgan_ethucy``).
ETHUCY_SUFFIX = "_ethucy"
#: The constant-velocity reference: one forecast, so every best-of-N protocol scores it alike.
REFERENCE_METHOD, SINGLE_FORECAST = "cv", "single forecast"


def method_label(experiment: str) -> str:
    return METHOD_LABELS.get(experiment, experiment)


def ordered_methods(experiments: pd.Series | Sequence[str]) -> list[str]:
    present = set(experiments)
    return [m for m in METHOD_ORDER if m in present] + sorted(present - set(METHOD_ORDER))


def run_value(run: pd.Series, key: str) -> float:
    """A run's metric as a float; NaN when the run lacks the key or logged null."""
    value = run.get(key)
    if value is None or isinstance(value, (list, dict)):
        return float("nan")
    return float(value)


@dataclass(frozen=True)
class Cell:
    """One (row, metric) cell of a method: which key each run reads it from."""

    row: str
    metric: str
    key: Callable[[pd.Series], str]


def fixed(key: str) -> Callable[[pd.Series], str]:
    return lambda run: key


def expected_seeds(runs: pd.DataFrame) -> int:
    """Seeds each method of a table is expected to have: every seed any of the table's runs has,
    finished or not (a sweep runs the same seeds for every method)."""
    return int(runs["seed"].nunique()) if len(runs) else 0


def summarise(runs: pd.DataFrame, cells: Sequence[Cell], by: str = "experiment") -> pd.DataFrame:
    """Long numeric table: per group of ``by`` and cell, mean and std (ddof 1) over the finished runs,
    ``n`` (runs with a finite value), ``runs`` (finished runs) and ``expected`` (seeds of the table)."""
    expected = expected_seeds(runs)
    rows = []
    for group, members in runs.groupby(by, sort=False):
        finished = complete(members)
        for cell in cells:
            values = pd.Series([run_value(run, cell.key(run)) for _, run in finished.iterrows()], dtype=float)
            valid = values.dropna()
            rows.append({by: group, "row": cell.row, "metric": cell.metric,
                         "mean": valid.mean() if len(valid) else float("nan"),
                         "std": valid.std() if len(valid) > 1 else float("nan"),
                         "n": len(valid), "runs": len(finished), "expected": expected})
    return pd.DataFrame(rows, columns=[by, "row", "metric", "mean", "std", "n", "runs", "expected"])


def format_cell(mean: float, std: float, pm: str, digits: int = 2, n: int | None = None,
                expected: int | None = None, runs: int | None = None, scale: float = 1.0) -> str:
    """``mean ± std``; ``(n=k/K)`` when fewer seeds than expected; ``missing`` (no finished run) and
    ``-`` (not applicable) for no value."""
    if runs == 0:
        return MISSING
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return NOT_APPLICABLE
    text = f"{scale * mean:.{digits}f}"
    if std is not None and not (isinstance(std, float) and math.isnan(std)):
        text += f"{pm}{scale * std:.{digits}f}"
    if n is not None and expected is not None and n < expected:
        text += f" (n={n}/{expected})"
    return text


def formatted(long: pd.DataFrame, pm: str, formats: dict[str, tuple[int, float]] | None = None) -> pd.Series:
    """Every cell of a long table as text; ``formats`` maps a metric to (digits, scale)."""
    formats = formats or {}
    texts = []
    for _, r in long.iterrows():
        digits, scale = formats.get(r["metric"], (2, 1.0))
        texts.append(format_cell(r["mean"], r["std"], pm, digits, n=r["n"], expected=r["expected"], runs=r["runs"],
                                 scale=scale))
    return pd.Series(texts,
                     index=long.index, dtype=object)


def seeds_text(runs: int, expected: int) -> str:
    return str(runs) if runs >= expected else f"{runs}/{expected}"


def missing_notes(runs: pd.DataFrame, label: Callable[[object], str] = method_label, by: str = "experiment") -> list[str]:
    """One line per run a table expected but cannot use (see :func:`expected_seeds`): which, which
    seed, why (failed with its error, pending, incomplete, or no run found)."""
    notes = []
    seeds = sorted(runs["seed"].dropna().unique())
    for group, members in runs.groupby(by, sort=False):
        have = set(complete(members)["seed"])
        for seed in (s for s in seeds if s not in have):
            tried = members[members["seed"] == seed]
            why = "no run found"
            if len(tried):
                run = tried.iloc[0]
                why = run["status"] + (f": {run['error']}" if isinstance(run.get("error"), str) and run["error"] else "")
            notes.append(f"missing: {label(group)}, seed {seed} ({why})")
    return notes


def table_runs(runs: pd.DataFrame) -> pd.DataFrame:
    """Runs of Tables 2 and 3 (and the intention and extra tables): LOKI-format data, no oracle intentions."""
    keep = (runs["data"] != "ethucy") & runs["oracle_intention_hz"].isna()
    return runs[keep]


def max_samples(runs: pd.DataFrame, stage: str) -> int:
    """The largest N with metric columns (20 in the paper)."""
    ns = sample_settings(runs.columns, stage)
    if not ns:
        raise KeyError(f"no {stage}/N<k>/... metric columns in the runs")
    return max(ns)


def protocol_key(stage: str, n: int, name: str, group: str, protocol: str | None) -> Callable[[pd.Series], str]:
    """Per run, the key of the metric under ``protocol`` (the run's primary one when None or equal)."""
    def key(run: pd.Series) -> str:
        if protocol is None or run["protocol"] == protocol:
            return metric_key(stage, n, name, group)
        return metric_key(stage, n, name, group, protocol)
    return key


def trajectory_table(runs: pd.DataFrame, n: int, stage: str = "test", protocol: str | None = None) -> pd.DataFrame:
    """Long numeric table: one row per (method, category, metric) with mean, std, seeds, protocol."""
    runs = table_runs(runs)
    names = best_of_names(n)
    cells = [Cell(group, name, protocol_key(stage, n, name, group, protocol))
             for group in schema.CATEGORIES for name in names]
    long = summarise(runs, cells).rename(columns={"row": "category"})
    protocols = runs.groupby("experiment", sort=False)["protocol"].first()
    long["protocol"] = [(protocol or protocols[e]) if n > 1 else "single sample" for e in long["experiment"]]
    return long


def methods_wide(long: pd.DataFrame, pm: str, rows: Sequence[str], row_labels: dict[str, str],
                 formats: dict[str, tuple[int, float]] | None = None, label: Callable[[str], str] = method_label,
                 footer: Sequence[str] = ("seeds",)) -> pd.DataFrame:
    """The paper's layout: ``rows`` as rows, (method, metric) as columns, "mean ± std" cells, then
    the footer rows (``seeds``: finished/expected; ``protocol``: each method's best-of-N)."""
    methods = ordered_methods(long["experiment"])
    names = list(dict.fromkeys(long["metric"]))
    columns = pd.MultiIndex.from_tuples([(label(m), name) for m in methods for name in names])
    table = pd.DataFrame(index=[row_labels[r] for r in rows], columns=columns, dtype=object)
    for (_, row), text in zip(long.iterrows(), formatted(long, pm, formats)):
        table.loc[row_labels[row["category"]], (label(row["experiment"]), row["metric"])] = text
    first = long.groupby("experiment", sort=False).first()
    for name in footer:
        values = {m: seeds_text(int(first.loc[m, "runs"]), int(first.loc[m, "expected"])) if name == "seeds"
                  else str(first.loc[m, name]) for m in methods}
        table.loc[name] = [values[m] if i == 0 else "" for m in methods for i, _ in enumerate(names)]
    return table.fillna(NOT_APPLICABLE)


def trajectory_wide(long: pd.DataFrame, pm: str, label: Callable[[str], str] = method_label) -> pd.DataFrame:
    """Tables 2 and 3: categories as rows, (method, ADE/FDE) as columns."""
    return methods_wide(long, pm, schema.CATEGORIES, CATEGORY_LABELS, label=label, footer=("seeds", "protocol"))


def intention_runs(runs: pd.DataFrame, stage: str) -> pd.DataFrame:
    """Runs (finished or not) of the methods that predict intentions: some finished run of the
    method has a non-null N = 1 vehicle intention accuracy."""
    runs = table_runs(runs)
    column = metric_key(stage, 1, "intent_acc", "vehicle")
    if column not in runs.columns:
        return runs.iloc[0:0]
    finished = complete(runs)
    predicting = set(finished.loc[finished[column].notna(), "experiment"])
    return runs[runs["experiment"].isin(predicting)]


def intention_table(runs: pd.DataFrame, stage: str = "test") -> pd.DataFrame:
    """Long numeric table of intention accuracy and balanced accuracy (fractions): per method,
    setting (N = 1, N = max) and agent type; empty when no method predicts intentions."""
    runs = intention_runs(runs, stage)
    if runs.empty:
        return pd.DataFrame()
    n_multi = max_samples(complete(runs), stage)
    cells = [Cell(f"{setting(n)}/{agent}", metric, fixed(metric_key(stage, n, metric, agent)))
             for n in (1, n_multi) for agent in schema.AGENT_TYPES for metric in ("intent_acc", "intent_bacc")]
    return summarise(runs, cells)


INTENTION_METRICS = {"intent_acc": "accuracy", "intent_bacc": "balanced accuracy"}


def intention_wide(long: pd.DataFrame, pm: str) -> pd.DataFrame:
    """Two rows per method (the reference first): N = 1 and N = max with what each means; columns
    (agent type, accuracy | balanced accuracy) in %, and the seeds."""
    settings = list(dict.fromkeys(r.split("/")[0] for r in long["row"]))
    setting_label = {s: INTENTION_SETTINGS["single" if setting_samples(s) == 1 else "multi"].format(n=setting_samples(s))
                     for s in settings}
    columns = [f"{AGENT_LABELS[a]} {INTENTION_METRICS[m]}" for a in schema.AGENT_TYPES for m in INTENTION_METRICS]
    methods = ordered_methods(long["experiment"])
    index = pd.MultiIndex.from_tuples([(m, s) for m in methods for s in settings])
    table = pd.DataFrame(index=index, columns=["samples", *columns, "seeds"], dtype=object)
    texts = formatted(long, pm, {m: (1, 100.0) for m in INTENTION_METRICS})
    for (_, row), text in zip(long.iterrows(), texts):
        row_setting, agent = row["row"].split("/")
        table.loc[(row["experiment"], row_setting), f"{AGENT_LABELS[agent]} {INTENTION_METRICS[row['metric']]}"] = text
        table.loc[(row["experiment"], row_setting), "seeds"] = seeds_text(int(row["runs"]), int(row["expected"]))
    table["samples"] = [setting_label[s] for _, s in table.index]
    table.index = [method_label(m) for m, _ in table.index]
    return table.fillna(NOT_APPLICABLE)


def absent_key_notes(runs: pd.DataFrame, keys: Sequence[str], what: str) -> list[str]:
    """One line per finished run that has none of ``keys`` (a run older than those metrics)."""
    finished = complete(runs)
    present = [k for k in keys if k in finished.columns]
    lacking = finished[finished[present].isna().all(axis=1)] if present else finished
    return [f"no {what} in {method_label(r['experiment'])}, seed {r['seed']} (an older run): averaged without it"
            for _, r in lacking.iterrows()]


#: The extra metrics of N > 1 (name in metrics.json -> column label, (digits, scale)).
EXTRA_METRICS: dict[str, tuple[str, tuple[int, float]]] = {
    "miss_rate": ("miss rate @2 m (%)", (1, 100.0)),
    "brier_minFDE": ("Brier-minFDE (m)", (2, 1.0)),
    "kde_nll": ("KDE NLL (nats)", (2, 1.0)),
}


def extra_metrics_table(runs: pd.DataFrame, stage: str = "test") -> pd.DataFrame:
    """Long numeric table of miss rate, Brier-minFDE and KDE NLL at N = max per category; empty when
    no run has any of those keys (runs older than the metrics)."""
    runs = table_runs(runs)
    finished = complete(runs)
    if finished.empty:
        return pd.DataFrame()
    n = max_samples(finished, stage)
    present = [m for m in EXTRA_METRICS if any(metric_key(stage, n, m, g) in runs.columns for g in schema.CATEGORIES)]
    if not present or n == 1:
        return pd.DataFrame()
    cells = [Cell(group, EXTRA_METRICS[m][0], fixed(metric_key(stage, n, m, group)))
             for group in schema.CATEGORIES + ("all",) for m in present]
    return summarise(runs, cells).rename(columns={"row": "category"}).assign(N=n)


def extra_wide(long: pd.DataFrame, pm: str) -> pd.DataFrame:
    formats = {label: fmt for label, fmt in EXTRA_METRICS.values()}
    return methods_wide(long, pm, schema.CATEGORIES + ("all",), CATEGORY_LABELS, formats)


def annotation_frequency_table(runs: pd.DataFrame, stage: str = "test") -> pd.DataFrame:
    """Oracle-intention runs: ADE (N = 1) and minADE (N = max) per category and annotation frequency."""
    oracle = runs[runs["oracle_intention_hz"].notna()]
    if complete(oracle).empty:
        return pd.DataFrame()
    oracle = oracle.assign(hz=oracle["oracle_intention_hz"].astype(float))
    n_multi = max_samples(complete(oracle), stage)
    cells = [Cell(group, name, fixed(metric_key(stage, n, name, group)))
             for n, name in ((1, "ADE"), (n_multi, "minADE")) for group in schema.CATEGORIES + ("all",)]
    long = summarise(oracle, cells, by="hz").rename(columns={"row": "category"})
    long.insert(1, "N", [1 if m == "ADE" else n_multi for m in long["metric"]])
    order = {c: i for i, c in enumerate(schema.CATEGORIES + ("all",))}
    long = long.assign(_order=long["category"].map(order))
    return long.sort_values(["N", "_order", "hz"], ascending=[True, True, False]).drop(columns="_order") \
        .reset_index(drop=True)


def annotation_frequency_wide(freq: pd.DataFrame, pm: str) -> pd.DataFrame:
    """Rows (metric, N, category) in the paper's category order; columns the frequency, 5 Hz first."""
    cells = freq.assign(value=formatted(freq, pm),
                        row=[f"{m} (N = {n}): {CATEGORY_LABELS[c]}" for m, n, c in zip(freq["metric"], freq["N"], freq["category"])])
    wide = cells.pivot_table(index="row", columns="hz", values="value", aggfunc="first").sort_index(axis=1, ascending=False)
    wide = wide.reindex(list(dict.fromkeys(cells["row"])))
    wide.columns = [f"{hz:g} Hz" for hz in wide.columns]
    wide.index.name = None
    return wide


def ethucy_table(runs: pd.DataFrame, stage: str = "test") -> pd.DataFrame:
    """minADE/minFDE per ETH/UCY split for our reruns (mean over seeds) and the published rows."""
    eth = runs[runs["data"] == "ethucy"]
    columns = list(ETHUCY_SPLITS) + ["AVG", "protocol", "source"]
    table = pd.DataFrame(columns=columns, dtype=object)
    if not complete(eth).empty:
        n = max_samples(complete(eth), stage)
        methods = {experiment.removesuffix(ETHUCY_SUFFIX): experiment for experiment in eth["experiment"].unique()}
        for method in ordered_methods(list(methods)):
            runs_e = eth[eth["experiment"] == methods[method]]
            expected = expected_seeds(runs_e)
            cells, means = [], []
            for split in ETHUCY_SPLITS:
                tried = runs_e[runs_e["split"] == split]
                runs_s = complete(tried)
                if runs_s.empty:
                    cells.append(MISSING if len(tried) else NOT_APPLICABLE)
                    continue
                ade = runs_s.apply(lambda r: run_value(r, metric_key(stage, n, "minADE", "all")), axis=1)
                fde = runs_s.apply(lambda r: run_value(r, metric_key(stage, n, "minFDE", "all")), axis=1)
                means.append((ade.mean(), fde.mean()))
                note = f" (n={len(runs_s)}/{expected})" if len(runs_s) < expected else \
                    f" ({len(runs_s)} seeds)" if len(runs_s) > 1 else ""
                cells.append(f"{ade.mean():.2f}/{fde.mean():.2f}{note}")
            avg = NOT_APPLICABLE if len(means) < len(ETHUCY_SPLITS) else "{:.2f}/{:.2f}".format(*np.mean(means, axis=0))
            protocol = SINGLE_FORECAST if method == REFERENCE_METHOD else runs_e["protocol"].iloc[0]
            table.loc[method_label(method)] = cells + [avg, protocol, "this rerun"]
    for name, (protocol, numbers) in PUBLISHED_ETHUCY.items():
        cells = [f"{numbers[s][0]:.2f}/{numbers[s][1]:.2f}" for s in ETHUCY_SPLITS]
        avg = np.mean([numbers[s] for s in ETHUCY_SPLITS], axis=0)
        table.loc[name] = cells + [f"{avg[0]:.2f}/{avg[1]:.2f}", protocol, "published"]
    return table


def write_table(name: str, out_dir: Path, numeric: pd.DataFrame, render: Callable[[str], pd.DataFrame],
                caption: str, notes: Sequence[str] = ()) -> list[Path]:
    """``name``.csv (numeric), ``name``.md and ``name``.tex (formatted by ``render(pm)``), the notes
    (missing runs) under the Markdown table and as comments in the LaTeX file."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{name}.csv", out_dir / f"{name}.md", out_dir / f"{name}.tex"]
    numeric.to_csv(paths[0], index=numeric.index.name is not None)
    markdown = render(" ± ")
    if isinstance(markdown.columns, pd.MultiIndex):  # "Ours + IC ADE": one header row in Markdown
        markdown.columns = [" ".join(str(part) for part in col if str(part)) for col in markdown.columns]
    note_text = "".join(f"\n- {note}" for note in notes)
    paths[1].write_text(f"{caption}\n\n{markdown.to_markdown(disable_numparse=True)}\n{note_text}{chr(10) if notes else ''}")
    tex = render(r" $\pm$ ")
    tex = tex.map(lambda v: tex_escape(v) if isinstance(v, str) else v)
    tex.index = tex.index.map(lambda i: tuple(tex_escape(str(p)) for p in i) if isinstance(i, tuple) else tex_escape(str(i)))
    tex.columns = tex.columns.map(lambda c: tuple(tex_escape(str(p)) for p in c) if isinstance(c, tuple) else tex_escape(str(c)))
    comments = "".join(f"% {note}\n" for note in notes)
    paths[2].write_text(comments + tex.to_latex(escape=False, caption=tex_escape(caption), label=f"tab:{name}"))
    return paths


def tex_escape(text: str) -> str:
    """LaTeX's special characters of our labels (the cells' own $\\pm$ is left alone)."""
    for char in ("%", "_", "&", "#"):
        text = text.replace(char, "\\" + char)
    return text.replace("±", r"$\pm$")
