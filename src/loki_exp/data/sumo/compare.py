"""The benchmark's statistics next to the paper's (Table 1 and the supplement's label-count table).

The paper numbers are the published ones (Girase et al., ICCV 2021): 644 scenarios, 21.6 agents per
frame, and the instance counts of each vehicle state and pedestrian action. Ours are the numbers of
``python -m loki_exp.data stats`` (:mod:`loki_exp.data.stats`), computed from the same reader tables.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from loki_exp.data import schema
from loki_exp.data.loki import load_scenes
from loki_exp.data.stats import label_counts, table1_row

PAPER_SCENARIOS = 644
PAPER_AGENTS_PER_FRAME = 21.6
PAPER_MEAN_SCENARIO_SECONDS = 12.6
#: Supplement, "Details of the LOKI dataset": instances per label.
PAPER_VEHICLE_STATES: dict[str, int] = {
    "Stopped": 130743, "Parked": 127150, "Lane change to the left": 2120, "Lane change to the right": 2087,
    "Cut in to the left": 347, "Cut in to the right": 736, "Turn left": 15190, "Turn right": 13171,
    "Other moving": 206243,
}
PAPER_PEDESTRIAN_ACTIONS: dict[str, int] = {
    "Stopped": 32538, "Moving": 241889, "Waiting to cross": 49576, "Crossing the road": 64870,
}


def _shares(counts: pd.Series, vocabulary: tuple[str, ...]) -> pd.Series:
    counts = counts.reindex(list(vocabulary), fill_value=0)
    return 100.0 * counts / max(int(counts.sum()), 1)


def _instances(labels: pd.DataFrame, category: str) -> pd.Series:
    """Instances per label of one category of :func:`~loki_exp.data.stats.label_counts`."""
    return labels[labels["category"] == category].set_index("label")["instances"]


def comparison(root: str | Path) -> pd.DataFrame:
    """Rows (group, quantity, ours, paper); shares in percent of the group's boxes.

    Ours come from :mod:`loki_exp.data.stats` (the Table 1 row and the label counts), so this
    comparison and ``python -m loki_exp.data stats`` are one statistics path.
    """
    tables = load_scenes(root)
    tracks, frames = tables.tracks, tables.frames
    row = table1_row(tables).iloc[0]
    labels = label_counts(tables)
    seconds = frames.groupby("scenario")["t"].max() + 0.2  # a scenario of n frames lasts n / 5 Hz
    rows = [
        ("dataset", "scenarios", row["# scenarios"], PAPER_SCENARIOS),
        ("dataset", "mean scenario length (s)", seconds.mean(), PAPER_MEAN_SCENARIO_SECONDS),
        ("dataset", "agents per frame", row["avg agents per frame"], PAPER_AGENTS_PER_FRAME),
    ]
    paper_vehicles = sum(PAPER_VEHICLE_STATES.values())
    paper_people = sum(PAPER_PEDESTRIAN_ACTIONS.values())
    is_vehicle = tracks["agent_type"] == "vehicle"
    rows.append(("class mix (% of boxes)", "vehicles", 100.0 * is_vehicle.mean(),
                 100.0 * paper_vehicles / (paper_vehicles + paper_people)))
    rows.append(("class mix (% of boxes)", "pedestrians", 100.0 * (~is_vehicle).mean(),
                 100.0 * paper_people / (paper_vehicles + paper_people)))
    for name, share in _shares(tracks["agent_class"].value_counts(), schema.AGENT_CLASSES).items():
        rows.append(("class mix (% of boxes)", name, share, float("nan")))  # the paper gives no per-class counts
    for category, group, vocabulary, published in (
        ("vehicle state", "vehicle state (% of vehicle boxes)", schema.VEHICLE_STATES, PAPER_VEHICLE_STATES),
        ("pedestrian action", "pedestrian action (% of pedestrian boxes)", schema.PEDESTRIAN_ACTIONS,
         PAPER_PEDESTRIAN_ACTIONS),
    ):
        ours = _shares(_instances(labels, category), vocabulary)
        paper = _shares(pd.Series(published), vocabulary)
        rows += [(group, k, ours[k], paper[k]) for k in vocabulary]
    return pd.DataFrame(rows, columns=["group", "quantity", "ours", "paper"])


def to_markdown(table: pd.DataFrame) -> str:
    """A GitHub table (no extra dependency): numbers with 2 decimals, '-' where the paper has none."""
    def fmt(v: float) -> str:
        return "-" if pd.isna(v) else (f"{v:.0f}" if float(v).is_integer() else f"{v:.2f}")

    lines = ["| group | quantity | ours | paper |", "|---|---|---:|---:|"]
    lines += [f"| {r.group} | {r.quantity} | {fmt(r.ours)} | {fmt(r.paper)} |" for r in table.itertuples()]
    return "\n".join(lines)
