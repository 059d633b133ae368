"""Reading runs: one row per run folder (identity, resolved settings, every metric key)."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any, Iterable

import pandas as pd
import yaml

log = logging.getLogger(__name__)

#: Identity columns every metrics.json carries (written by loki_exp.callbacks.MetricsJsonWriter).
IDENTITY = ("experiment", "model", "data", "seed", "protocol")
#: Overrides that are columns of the tables (or the seeds averaged over), not settings of a method.
TABLE_KEYS = ("seed", "+experiment", "experiment", "data.split", "model.oracle_intention_hz")
#: Overrides that change what a run logs or shows, not what it trains or measures.
PRESENTATION_KEYS = ("logger", "callbacks.progress_bar", "callbacks.bev_plots", "callbacks.summary_table")
_NOT_SETTINGS = frozenset(k.lstrip("+") for k in TABLE_KEYS + PRESENTATION_KEYS)


class RunFileError(ValueError):
    """A metrics.json that cannot be used; the message names the file and what was expected."""


def find_metrics_files(paths: Iterable[Path]) -> list[Path]:
    """Every metrics.json under the given run or sweep folders (or the files themselves), sorted."""
    found: list[Path] = []
    for path in paths:
        path = Path(path)
        if path.is_file():
            found.append(path)
        elif path.is_dir():
            found.extend(sorted(path.rglob("metrics.json")))
        else:
            log.warning("%s does not exist; skipped", path)
    return sorted(set(found))


def _select(config: dict[str, Any], dotted: str) -> Any:
    node: Any = config
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def read_run(path: Path) -> dict[str, Any]:
    """One run's row: identity, ``split`` and ``oracle_intention_hz`` from its config, every metric."""
    try:
        payload = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise RunFileError(f"{path}: line {err.lineno}: not valid JSON ({err.msg})") from err
    if not isinstance(payload, dict):
        raise RunFileError(f"{path}: expected a JSON object of metric keys, got {type(payload).__name__}")
    missing = [key for key in IDENTITY if key not in payload]
    if missing:
        raise RunFileError(f"{path}: missing run identity keys {missing}; expected a loki_exp metrics.json")
    config = payload.pop("config", {}) or {}
    overrides_file = path.parent / ".hydra" / "overrides.yaml"
    if overrides_file.is_file():
        payload["overrides"] = yaml.safe_load(overrides_file.read_text()) or []
    row = dict(payload)
    row["overrides"] = " ".join(payload.get("overrides", []))
    row["settings"] = run_settings(payload.get("overrides", []))
    row["run_dir"] = str(path.parent)
    row["split"] = _select(config, "data.split")
    row["oracle_intention_hz"] = _select(config, "model.oracle_intention_hz")
    return row


def run_settings(overrides: Iterable[str]) -> str:
    """The command-line overrides that change a method (all but seeds, table columns, logging)."""
    kept = [o for o in overrides if o.split("=", 1)[0].lstrip("~+") not in _NOT_SETTINGS and not o.startswith("hydra.")]
    return " ".join(sorted(kept))


def separate_settings(frame: pd.DataFrame) -> pd.DataFrame:
    """Runs of one experiment with different settings (``debug=smoke`` next to a full run, another
    ``epochs``) are never averaged as if they were seeds: each setting becomes its own method,
    ``experiment [settings]``; the run with no extra setting (else the most common) keeps the plain name."""
    frame = frame.copy()
    for experiment, runs in frame.groupby("experiment"):
        counts = runs["settings"].value_counts()
        if len(counts) < 2:
            continue
        log.warning("experiment %s has runs with %d different settings; tabulated separately: %s",
                    experiment, len(counts), list(counts.index))
        plain = "" if "" in counts.index else counts.index[0]
        other = (frame["experiment"] == experiment) & (frame["settings"] != plain)
        frame.loc[other, "experiment"] = [f"{experiment} [{s}]" for s in frame.loc[other, "settings"]]
    return frame


def load_runs(paths: Iterable[Path]) -> pd.DataFrame:
    """A DataFrame with one row per run found under ``paths``; raises when there is none."""
    files = find_metrics_files(paths)
    if not files:
        raise RunFileError(f"no metrics.json under {[str(p) for p in paths]}")
    frame = separate_settings(pd.DataFrame([read_run(f) for f in files]))
    log.info("read %d runs: %s", len(frame), frame.groupby("experiment").size().to_dict())
    return frame
