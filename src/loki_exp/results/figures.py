"""The paper's figures as PNG (matplotlib, Agg): ADE vs annotation frequency, intention accuracy vs
future horizon, intention confusion matrices. Each takes the runs' DataFrame (or a long table) and
returns the file written. Axes are in metres and seconds (Hz for a frequency); text is sized to be
read at 100 % zoom. A method averaged over fewer seeds than the figure expects says ``(n=k/K)``."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from loki_exp.data import schema  # noqa: E402
from loki_exp.metric_keys import metric_key, parse, step_prefix  # noqa: E402
from loki_exp.results.collect import complete  # noqa: E402
from loki_exp.results.tables import (  # noqa: E402
    AGENT_LABELS, CATEGORY_LABELS, INTENTION_SETTINGS, expected_seeds, intention_runs, max_samples, method_label,
    ordered_methods,
)

VOCABULARY = {"vehicle": (schema.VEHICLE_INTENTS, schema.VEHICLE_SCORED_INTENTS),
              "pedestrian": (schema.PEDESTRIAN_INTENTS, schema.PEDESTRIAN_SCORED_INTENTS)}
#: Future steps of LOKI-format data are 5 Hz frames (DESIGN.md: 25 frames = 5 s).
FRAME_PERIOD_S = 0.2
DPI = 110
plt.rcParams.update({"font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10, "legend.fontsize": 9})


def save(fig: plt.Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()  # grids of panels: keep titles clear of the x labels above them
    fig.savefig(path, dpi=DPI, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return path


def seeds_note(n: int, expected: int) -> str:
    return f" (n={n}/{expected})" if n < expected else ""


def annotation_frequency_figure(freq: pd.DataFrame, path: Path) -> Path:
    """(min)ADE against the oracle intentions' annotation frequency, a line per category; the top
    axis gives the interval between annotations in seconds."""
    settings = sorted(freq["N"].unique())
    fig, axes = plt.subplots(1, len(settings), figsize=(5.5 * len(settings), 4.2), squeeze=False)
    for ax, n in zip(axes[0], settings):
        for category, rows in freq[freq["N"] == n].groupby("category", sort=False):
            rows = rows.sort_values("hz", ascending=False)
            if rows["mean"].isna().all():  # no target of this category in the test split
                continue
            note = seeds_note(int(rows["n"].min()), int(rows["expected"].max()))
            colour = f"C{list(CATEGORY_LABELS).index(category)}"  # the same colour per category in every run
            ax.errorbar(rows["hz"], rows["mean"], yerr=rows["std"].fillna(0), marker="o", capsize=3, color=colour,
                        label=CATEGORY_LABELS[category] + note)
        ax.set_xticks(sorted(freq["hz"].unique()), [f"{hz:g}" for hz in sorted(freq["hz"].unique())])
        ax.invert_xaxis()  # 5 Hz (every frame) on the left, as annotation gets sparser to the right
        ax.set_xlabel("annotation frequency of the oracle intentions [Hz]")
        ax.set_ylabel("ADE [m]" if n == 1 else f"minADE (N = {n}) [m]")
        inverse = lambda x: 1 / np.maximum(x, 1e-6)
        top = ax.secondary_xaxis("top", functions=(inverse, inverse))
        intervals = sorted(1 / freq["hz"].unique())
        top.set_xticks(intervals, [f"{s:.2g}" for s in intervals])
        top.set_xlabel("interval between annotations [s]")
        ax.set_title(f"N = {n}")
        ax.grid(alpha=0.3)
        ax.legend()
    return save(fig, path)


def step_columns(runs: pd.DataFrame, stage: str, n: int, agent_type: str) -> list[str]:
    prefix = step_prefix(stage, n, "intent_acc_step", agent_type)
    return sorted((c for c in runs.columns if isinstance(c, str) and c.startswith(prefix)),
                  key=lambda c: parse(c).step)


def horizon_figure(runs: pd.DataFrame, path: Path, stage: str = "test") -> Path | None:
    """Frame-wise intention accuracy against the future horizon in seconds (paper Fig. 5): vehicles and
    pedestrians (rows), N = 1 and N = max (columns), a line per method (mean ± std over seeds)."""
    runs = intention_runs(runs, stage)
    finished = complete(runs)
    if finished.empty:
        return None
    expected = expected_seeds(runs)
    settings = (1, max_samples(finished, stage))
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharey=True)
    for row, agent_type in enumerate(schema.AGENT_TYPES):
        for col, n in enumerate(settings):
            ax = axes[row, col]
            columns = step_columns(finished, stage, n, agent_type)
            horizon = np.array([parse(c).step for c in columns]) * FRAME_PERIOD_S
            for experiment in ordered_methods(runs["experiment"]):
                values = finished.loc[finished["experiment"] == experiment, columns].astype(float)
                values = values.dropna(how="all")
                if values.empty:
                    continue
                mean, std = values.mean().to_numpy(), values.std().fillna(0).to_numpy()
                ax.plot(horizon, mean, marker=".", label=method_label(experiment) + seeds_note(len(values), expected))
                ax.fill_between(horizon, mean - std, mean + std, alpha=0.2)
            setting = INTENTION_SETTINGS["single" if n == 1 else "multi"].format(n=n)
            ax.set_title(f"{AGENT_LABELS[agent_type]}, {setting}")
            ax.set_xlabel("future horizon [s]")
            ax.set_xlim(0, None)
            ax.set_ylim(0, 1)
            ax.grid(alpha=0.3)
        axes[row, 0].set_ylabel("intention accuracy")
    axes[0, 0].legend(loc="lower left")
    return save(fig, path)


def summed_confusion(runs: pd.DataFrame, key: str) -> np.ndarray | None:
    matrices = [np.asarray(m, dtype=float) for m in runs[key] if isinstance(m, list)] if key in runs else []
    return np.sum(matrices, axis=0) if matrices else None


def confusion_figure(runs: pd.DataFrame, experiment: str, path: Path, stage: str = "test") -> Path | None:
    """Row-normalised confusion matrices (summed over seeds) of one method, vehicles and pedestrians
    (rows), N = 1 and N = max (columns): rows are the scored ground-truth classes (with their frame
    counts), columns every predicted class of the vocabulary."""
    runs = complete(intention_runs(runs, stage))
    runs = runs[runs["experiment"] == experiment]
    if runs.empty:
        return None
    settings = (1, max_samples(runs, stage))
    fig, axes = plt.subplots(2, 2, figsize=(12, 10))
    for row, agent_type in enumerate(schema.AGENT_TYPES):
        names, scored = VOCABULARY[agent_type]
        for col, n in enumerate(settings):
            ax = axes[row, col]
            matrix = summed_confusion(runs, metric_key(stage, n, "intent_confusion", agent_type))
            if matrix is None:
                ax.set_axis_off()
                continue
            counts = matrix[list(scored)]
            totals = counts.sum(1)
            rates = counts / np.clip(totals[:, None], 1, None)
            ax.imshow(rates, vmin=0, vmax=1, cmap="Blues")
            for (i, j), value in np.ndenumerate(rates):
                ax.text(j, i, f"{value:.2f}", ha="center", va="center", fontsize=8,
                        color="white" if value > 0.5 else "black")
            ax.set_xticks(range(len(names)), names, rotation=45, ha="right")
            ax.set_yticks(range(len(scored)), [f"{names[i]} ({int(t)})" for i, t in zip(scored, totals)])
            ax.set_xlabel("predicted intention")
            ax.set_ylabel("ground-truth intention (frames)")
            setting = INTENTION_SETTINGS["single" if n == 1 else "multi"].format(n=n)
            ax.set_title(f"{method_label(experiment)}: {AGENT_LABELS[agent_type].lower()}\n{setting}")
    return save(fig, path)
