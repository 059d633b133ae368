"""Reading runs: one row per run folder (identity, resolved settings, every metric key, status).

Besides the finished runs, the rows include the runs a table expected but cannot use, so that
tables mark them instead of silently averaging fewer seeds: a metrics.json without test results
(``status`` ``incomplete``), and every job a sweep's ``sweep.json`` lists that left no metrics.json
(``failed``, or ``pending`` when it never ran or was killed in flight).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any, Iterable

import pandas as pd
import yaml

from loki_exp.sweep import FAILED, IDENTITY, STATUS_FILE, incomplete_reason, read_status

log = logging.getLogger(__name__)

COMPLETE, INCOMPLETE = "complete", "incomplete"
#: Overrides that are columns of the tables (or the seeds averaged over), not settings of a method.
TABLE_KEYS = ("seed", "+experiment", "experiment", "data.split", "model.oracle_intention_hz")
#: Overrides that change what a run logs or shows, not what it trains or measures.
PRESENTATION_KEYS = ("logger", "callbacks.progress_bar", "callbacks.bev_plots", "callbacks.summary_table")
#: Overrides that say where a run continues from, not what it trains: a resumed run ends
#: bit-identical to an uninterrupted one (tests/test_resume.py), so a sweep resumed with them is one setting.
RESUME_OVERRIDES = ("ckpt_path=last",)
#: Overrides that say how jobs are scheduled, not what one trains: the sweeps fix one thread per
#: job (``threads: 1``), so a job run through ``launcher=joblib`` computes what a sequential one does.
SCHEDULING_KEYS = ("launcher",)
#: Row columns that are not metrics (the rest of a row is metric keys).
ROW_KEYS = ("run", "run_dir", "status", "error", "overrides", "settings", "trained_on", "split", "oracle_intention_hz")
_NOT_SETTINGS = frozenset(k.lstrip("+") for k in TABLE_KEYS + PRESENTATION_KEYS + SCHEDULING_KEYS)


class RunFileError(ValueError):
    """A metrics.json that cannot be used; the message names the file and what was expected."""


def find_files(paths: Iterable[Path], name: str) -> list[tuple[Path, Path]]:
    """(file, root) for every ``name`` under the given folders (or the files themselves), sorted."""
    found: dict[Path, Path] = {}
    for path in paths:
        path = Path(path)
        if path.is_file():  # a file named on the command line is taken as it is
            if (path.name == STATUS_FILE) == (name == STATUS_FILE):
                found.setdefault(path, path.parent)
        elif path.is_dir():
            for file in sorted(path.rglob(name)):
                found.setdefault(file, path)
        else:
            log.warning("%s does not exist; skipped", path)
    return sorted(found.items())


def find_metrics_files(paths: Iterable[Path]) -> list[Path]:
    """Every metrics.json under the given run or sweep folders (or the files themselves), sorted."""
    return [file for file, _ in find_files(paths, "metrics.json")]


def run_name(folder: Path, root: Path) -> str:
    """A run's name relative to the folder it was found under: stable wherever the tree is copied."""
    relative = folder.resolve().relative_to(root.resolve()) if folder.resolve().is_relative_to(root.resolve()) else None
    return folder.name if relative is None or str(relative) == "." else relative.as_posix()


def _select(config: dict[str, Any], dotted: str) -> Any:
    node: Any = config
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def read_run(path: Path, root: Path | None = None) -> dict[str, Any]:
    """One run's row: identity, ``split`` and ``oracle_intention_hz`` from its config, every metric,
    ``status`` (complete, or incomplete: no test results yet) and ``run`` (relative to ``root``)."""
    try:
        payload = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise RunFileError(f"{path}: line {err.lineno}: not valid JSON ({err.msg})") from err
    if not isinstance(payload, dict):
        raise RunFileError(f"{path}: expected a JSON object of metric keys, got {type(payload).__name__}")
    missing = [key for key in IDENTITY if key not in payload]
    if missing:
        raise RunFileError(f"{path}: missing run identity keys {missing}; expected a loki_exp metrics.json")
    reason = incomplete_reason(payload)
    config = payload.pop("config", {}) or {}
    overrides_file = path.parent / ".hydra" / "overrides.yaml"
    if overrides_file.is_file():
        payload["overrides"] = yaml.safe_load(overrides_file.read_text()) or []
    row = dict(payload)
    row["overrides"] = " ".join(payload.get("overrides", []))
    row["settings"] = run_settings(payload.get("overrides", []))
    row["run_dir"] = str(path.parent)
    row["run"] = run_name(path.parent, root if root is not None else path.parent)
    row["status"] = COMPLETE if reason is None else INCOMPLETE
    row["error"] = reason
    row["trained_on"] = training_data(config)
    row["split"] = _select(config, "data.split")
    row["oracle_intention_hz"] = _select(config, "model.oracle_intention_hz")
    return row


def training_data(config: dict[str, Any]) -> str | None:
    """The simulations a ``data=synth`` run trained on, from its resolved config (``small seed 0 +
    traffic 2,3``), or None for other data (ETH/UCY's split is a table column of its own).

    Why: a changed default (the training split gained traffic draws on 2026-12-24) is no override, so
    the runs' settings cannot tell a sweep on the old split from one on the new."""
    source = _select(config, "data.source")
    if not isinstance(source, dict) or not str(source.get("_target_", "")).endswith(".SynthSource"):
        return None
    parts = [f"{source.get('preset')} seed {source.get('seed')}"]
    for key, name in (("extra_train_seeds", "seeds"), ("extra_train_traffic_seeds", "traffic")):
        if source.get(key):
            parts.append(f"{name} {','.join(map(str, source[key]))}")
    return " + ".join(parts)


def run_settings(overrides: Iterable[str]) -> str:
    """The command-line overrides that change a method (all but seeds, table columns, logging, scheduling)."""
    kept = [o for o in overrides if o.split("=", 1)[0].lstrip("~+") not in _NOT_SETTINGS and not o.startswith("hydra.")
            and o not in RESUME_OVERRIDES]
    return " ".join(sorted(kept))


def separate_settings(frame: pd.DataFrame) -> pd.DataFrame:
    """Runs of one experiment are never averaged as if they were seeds when they differ in setting
    (``debug=smoke`` next to a full run, another ``epochs``) or in the simulations they trained on
    (``trained_on``: a sweep before a change of the default training split next to one after it).
    Each variant becomes its own method, ``experiment [settings; trained on ...]``: the run with no
    extra setting (else the most common) keeps the plain name, and of its runs those that trained on
    what the newest run (the last by name: sweep folders are dated) trained on. A job that left no
    metrics.json has no config; it counts with the newest runs of its setting."""
    frame = frame.copy()
    trained = frame["trained_on"] if "trained_on" in frame else pd.Series(None, index=frame.index, dtype=object)
    for experiment, runs in frame.groupby("experiment"):
        counts = runs["settings"].value_counts()
        plain = "" if "" in counts.index else counts.index[0]
        labels: dict[Any, list[str]] = {index: [] if s == plain else [s] for index, s in runs["settings"].items()}
        older: set[str] = set()
        for _, variant in runs.groupby("settings"):
            known = trained[variant.index].dropna()
            if known.nunique() < 2:
                continue
            newest = known[variant.loc[known.index].sort_values("run", kind="stable").index[-1]]
            for index in known.index[known != newest]:
                labels[index].append(f"trained on {known[index]}")
                older.add(known[index])
        if len(counts) > 1:
            log.warning("experiment %s has runs with %d different settings; tabulated separately: %s",
                        experiment, len(counts), list(counts.index))
        if older:
            log.warning("experiment %s has runs that trained on other simulations than its newest; tabulated "
                        "separately: %s", experiment, sorted(older))
        for index, parts in labels.items():
            if parts:
                frame.loc[index, "experiment"] = f"{experiment} [{'; '.join(parts)}]"
    return frame


def unfinished_jobs(paths: Iterable[Path], have: set[Path]) -> tuple[list[dict[str, Any]], dict[Path, str]]:
    """Rows for the jobs of every sweep.json under ``paths`` that left no metrics.json (outside
    ``have``), and the last error of the failed jobs that did leave one (by run folder)."""
    rows, errors = [], {}
    for status_file, root in find_files(paths, STATUS_FILE):
        try:
            records = read_status(status_file)
        except ValueError as err:
            raise RunFileError(str(err)) from err
        for record in records:
            folder = (status_file.parent / record.dir).resolve()
            if folder in have:
                if record.status == FAILED:
                    errors[folder] = record.error
                continue
            identity = {key: record.identity.get(key) for key in IDENTITY}
            rows.append({**identity, "overrides": " ".join(record.overrides), "settings": run_settings(record.overrides),
                         "run_dir": str(folder), "run": run_name(status_file.parent / record.dir, root),
                         "status": record.status if record.status == FAILED else "pending", "error": record.error,
                         "split": record.identity.get("split"),
                         "oracle_intention_hz": record.identity.get("oracle_intention_hz")})
    return rows, errors


def load_runs(paths: Iterable[Path]) -> pd.DataFrame:
    """A DataFrame with one row per run found under ``paths`` (finished or not, see the module
    docstring), sorted by ``run``; raises when there is none."""
    paths = [Path(p) for p in paths]
    files = find_files(paths, "metrics.json")
    rows = [read_run(file, root) for file, root in files]
    missing, errors = unfinished_jobs(paths, {file.parent.resolve() for file, _ in files})
    for row in rows:
        row["error"] = errors.get(Path(row["run_dir"]).resolve(), row["error"])
    if not rows and not missing:
        raise RunFileError(f"no metrics.json under {[str(p) for p in paths]}")
    frame = pd.DataFrame(rows + missing).sort_values("run", kind="stable").reset_index(drop=True)
    frame = drop_repeats(separate_settings(frame))
    log.info("read %d runs (%d complete): %s", len(frame), int((frame["status"] == COMPLETE).sum()),
             frame.groupby("experiment").size().to_dict())
    return frame


#: Columns that make a run the same measurement as another (a seed of a method on a split/frequency).
SAME_RUN = ("experiment", "data", "split", "oracle_intention_hz", "seed")


def drop_repeats(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per measurement: a seed run twice (a job retried in a new sweep folder) keeps its
    finished run, the last by name among several, and says so; never two values for one seed."""
    keys = pd.Series(["|".join(map(str, values)) for values in zip(*(frame[c] for c in SAME_RUN))], index=frame.index)
    rank = (frame["status"] == COMPLETE).astype(int)
    order = frame.assign(_key=keys, _rank=rank).sort_values(["_key", "_rank", "run"], kind="stable")
    kept = order.drop_duplicates("_key", keep="last")
    for _, dropped in order[~order.index.isin(kept.index)].iterrows():
        log.warning("%s is another run of %s seed %s: ignored, the table uses %s", dropped["run"],
                    dropped["experiment"], dropped["seed"], kept.loc[kept["_key"] == dropped["_key"], "run"].iloc[0])
    return frame.loc[sorted(kept.index)].reset_index(drop=True)


def complete(runs: pd.DataFrame) -> pd.DataFrame:
    """The runs with results (the others only count as expected seeds)."""
    return runs[runs["status"] == COMPLETE]
