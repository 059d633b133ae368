"""Dataset statistics of a LOKI-format folder: the paper's Table 1 row, its label-count table, and
how stale an action label gets when it is annotated at a lower rate (the annotation-frequency study).

Counted from the reader's tables, so the real release and the SUMO benchmark are described by the
same numbers. Definitions: an *agent* is a (scenario, track_id) of an agent class; a *3D box* is a
tracks-table row, a *2D box* an agent record of label2d; *avg agents per frame* is 3D boxes over
frames; the annotation frequency is 1 / the median time step between frames. A label *held* at
rate r is the last one annotated at one frame in ``round(native / r)``; its staleness is the share of
labelled frames whose held label differs from the true one, averaged over where the annotated frames
fall (what the oracle-intention runs of ``sweeps/annotation_frequency.yaml`` lose going from 5 Hz down).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from loki_exp.data import schema
from loki_exp.data.loki import LokiTables, load_scenes


#: Annotation rates of the paper's annotation-frequency figure (Hz).
ANNOTATION_RATES_HZ: tuple[float, ...] = (5.0, 2.5, 1.67, 1.25, 1.0)


@dataclass
class DatasetStats:
    """``table1``: one row; ``labels``: columns category, label, instances; ``staleness``: columns
    agent type, rate (Hz), stride, labelled frames, stale (%)."""

    table1: pd.DataFrame
    labels: pd.DataFrame
    staleness: pd.DataFrame


def frame_period(frames: pd.DataFrame) -> tuple[float, float]:
    """(seconds per frame number, frame numbers per annotated frame): the medians over the scenarios."""
    steps = frames.sort_values(["scenario", "frame"]).groupby("scenario")[["t", "frame"]].diff().dropna()
    if not len(steps):
        return float("nan"), float("nan")
    return float(np.median(steps["t"] / steps["frame"])), float(np.median(steps["frame"]))


def table1_row(tables: LokiTables) -> pd.DataFrame:
    """# scenarios, # agents, # classes, # 3D / 2D boxes, avg agents per frame, annotation freq (Hz)."""
    tracks, frames = tables.tracks, tables.frames
    seconds, numbers = frame_period(frames)
    dt = seconds * numbers
    return pd.DataFrame([{
        "# scenarios": frames["scenario"].nunique(),
        "# agents": len(tracks[["scenario", "track_id"]].drop_duplicates()),
        "# classes": tracks["agent_class"].nunique(),
        "# boxes (3D)": len(tracks),
        "# boxes (2D)": len(tables.attributes_2d),
        "avg agents per frame": len(tracks) / len(frames) if len(frames) else float("nan"),
        "annotation freq (Hz)": round(1.0 / dt, 6) if dt > 0 else float("nan"),
    }])


def _counts(category: str, values: pd.Series, vocabulary: tuple[str, ...] = ()) -> list[dict]:
    """Instances per value; the vocabulary's labels come first (zeros included), others after."""
    observed = values.dropna().value_counts()
    labels = list(vocabulary) + sorted(v for v in observed.index if v not in vocabulary)
    return [{"category": category, "label": label, "instances": int(observed.get(label, 0))} for label in labels]


def label_counts(tables: LokiTables) -> pd.DataFrame:
    """Instances per vehicle state, pedestrian action, lane information, traffic light / sign state,
    road entrance/exit and potential destination box, pedestrian age and gender."""
    tracks, attrs = tables.tracks, tables.attributes_2d
    vehicles = tracks[tracks["agent_type"] == "vehicle"]
    pedestrians = tracks[tracks["agent_type"] == "pedestrian"]
    ped_2d = attrs[attrs["class_2d"].isin(schema.PEDESTRIAN_CLASSES)]
    lanes = attrs["lane_information"].dropna()
    rows = (
        _counts("vehicle state", vehicles["action"], schema.VEHICLE_STATES)
        + _counts("pedestrian action", pedestrians["action"], schema.PEDESTRIAN_ACTIONS)
        + _counts("lane information", lanes.explode(), schema.LANE_FLAG_NAMES)
        + [{"category": "lane information", "label": "records with lane information", "instances": len(lanes)}]
        + _counts("traffic light", tables.traffic_lights["states"].explode())
        + _counts("traffic sign", tables.traffic_signs["sign_type"])
        + [
            {"category": "road entrance/exit", "label": "boxes", "instances": len(tables.road_points)},
            {"category": "road entrance/exit", "label": "distinct markers",
             "instances": len(tables.road_points[["scenario", "track_id"]].drop_duplicates())},
            {"category": "potential destination", "label": "boxes", "instances": len(tables.destinations)},
        ]
        + _counts("age", ped_2d["age"])
        + _counts("gender", ped_2d["gender"])
    )
    return pd.DataFrame(rows, columns=["category", "label", "instances"])


def label_staleness(tables: LokiTables, rates_hz: tuple[float, ...] = ANNOTATION_RATES_HZ) -> pd.DataFrame:
    """Per agent type and rate: the share of labelled frames whose label differs from the one held since
    the last annotated frame, averaged over the phase of the annotation grid.

    With one frame in s annotated, a frame d = 0 … s − 1 frames after the last annotated one (each d
    equally often) carries that frame's label: staleness = (1 / s) Σ_d P(label_t ≠ label_{t−d}) over
    frames t whose frame t − d is in the same track with a label. NaN where no frame has one (tracks
    too short for the stride): no comparison is not a 0 % staleness.
    """
    seconds, numbers = frame_period(tables.frames)
    native_hz = 1.0 / (seconds * numbers)
    strides = {rate: max(1, int(round(native_hz / rate))) for rate in rates_hz}
    tracks = tables.tracks.dropna(subset=["action"]).sort_values(["scenario", "track_id", "frame"])
    rows = []
    for agent_type, group in tracks.groupby("agent_type", sort=True):
        by_track = group.groupby(["scenario", "track_id"], sort=False)
        changed = [0.0]  # P(label_t != label_{t-lag}) for lag = 0, 1, ..., once for every rate
        for lag in range(1, max(strides.values())):
            earlier = by_track[["frame", "action"]].shift(lag)
            same_track = (group["frame"] - earlier["frame"]) == lag * numbers  # no gap in between
            changed.append(float((group["action"] != earlier["action"])[same_track].mean())
                           if same_track.any() else float("nan"))
        for rate, stride in strides.items():
            rows.append({"agent type": agent_type, "rate (Hz)": rate, "stride": stride,
                         "labelled frames": len(group), "stale (%)": round(100.0 * sum(changed[:stride]) / stride, 3)})
    return pd.DataFrame(rows, columns=["agent type", "rate (Hz)", "stride", "labelled frames", "stale (%)"])


def dataset_stats(root: str | Path) -> DatasetStats:
    """The three tables for a LOKI-format folder (reads it; bad input raises DataFormatError)."""
    tables = load_scenes(root)
    return DatasetStats(table1=table1_row(tables), labels=label_counts(tables), staleness=label_staleness(tables))
