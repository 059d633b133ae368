"""Tracks table -> training windows (DESIGN.md "Samples", paper supplement §B.1).

Per scenario and anchor frame (the last observed frame, sliding by ``stride``): ``obs_len``
observed and ``pred_len`` future frames. Targets are agents present in all of them; other agents
present at the anchor are context. The intention at frame m is the action at m + ``intent_horizon``,
mapped to the model classes of :mod:`schema`; inputs carry only the observed (current) actions.

Evaluation categories of a target (paper Tables 2 and 3):
* ``pedestrian``: a pedestrian-type target;
* ``vehicle`` ("vehicles (non-static)"): a vehicle target that gets at least
  ``moving_min_distance`` metres away from its first observed position within the window;
* ``lane_change`` / ``turn``: a vehicle target whose action is a lane change / a turn in any of
  the window's frames.
Targets with a cut-in anywhere in the frames the window uses (its frames and the intention frames
after it) get ``has_loss = False`` (supplement §B.1). Windows with a lane-changing or turning target
get ``oversample_weight = rare_oversample``, which the training sampler uses.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import pandas as pd

from loki_exp.data import schema
from loki_exp.data.batch import SceneSample
from loki_exp.data.errors import DataFormatError

log = logging.getLogger(__name__)

LANE_CHANGE_STATES = ("Lane change to the left", "Lane change to the right")
TURN_STATES = ("Turn left", "Turn right")
CUT_IN_STATES = ("Cut in to the left", "Cut in to the right")


@dataclass(frozen=True)
class WindowConfig:
    """The ``windows:`` block of ``conf/data/*.yaml``."""

    obs_len: int = 15  # 3 s at 5 Hz
    pred_len: int = 25  # 5 s
    stride: int = 1  # frames between anchors (0.2 s)
    intent_horizon: int = 4  # q: intention = action q frames later (0.8 s)
    val_fraction: float = 0.1
    test_fraction: float = 0.2
    split_seed: int = 0
    rare_oversample: float = 3.0  # sampling weight of windows with a turning / lane-changing target
    moving_min_distance: float = 1.0  # metres; below this a vehicle target is static

    def __post_init__(self) -> None:
        """Out-of-range settings fail here, naming the ``data.windows`` key and its range."""
        for name in ("obs_len", "pred_len", "stride"):
            if getattr(self, name) < 1:
                raise ValueError(f"data.windows.{name} = {getattr(self, name)}; expected an integer >= 1")
        if self.intent_horizon < 0:
            raise ValueError(f"data.windows.intent_horizon = {self.intent_horizon}; expected an integer >= 0")
        for name in ("val_fraction", "test_fraction"):
            if not 0 <= getattr(self, name) < 1:
                raise ValueError(f"data.windows.{name} = {getattr(self, name)}; expected a fraction in [0, 1)")
        if self.val_fraction + self.test_fraction >= 1:
            raise ValueError(f"data.windows.val_fraction + test_fraction = {self.val_fraction + self.test_fraction}; "
                             "expected a sum below 1 (the rest is the training split)")
        if self.rare_oversample < 1:
            raise ValueError(f"data.windows.rare_oversample = {self.rare_oversample}; expected a weight >= 1")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> "WindowConfig":
        """From a Hydra/OmegaConf block; unknown keys are an error, not silently ignored."""
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(f"unknown window settings {unknown}; expected some of {sorted(names)}")
        return cls(**{k: values[k] for k in values})

    @property
    def length(self) -> int:
        return self.obs_len + self.pred_len


# ----------------------------------------------------------------------------------- splits
def split_scenarios(scenarios: Iterable[str], config: WindowConfig) -> dict[str, list[str]]:
    """Seeded scenario-level split; a split with a positive fraction gets at least one scenario."""
    names = sorted(set(scenarios))
    order = [names[i] for i in np.random.default_rng(config.split_seed).permutation(len(names))]
    sizes = {}
    for split, fraction in (("test", config.test_fraction), ("val", config.val_fraction)):
        sizes[split] = max(1, round(fraction * len(names))) if fraction > 0 else 0
    if sizes["test"] + sizes["val"] >= len(names):
        raise ValueError(f"{len(names)} scenarios cannot fill train, val ({config.val_fraction}) and "
                         f"test ({config.test_fraction}); give more scenarios or smaller fractions")
    test = order[: sizes["test"]]
    val = order[sizes["test"] : sizes["test"] + sizes["val"]]
    train = order[sizes["test"] + sizes["val"] :]
    return {"train": sorted(train), "val": sorted(val), "test": sorted(test)}


# ------------------------------------------------------------------------- per-scenario grids
@dataclass
class _Grid:
    """Dense [agent, frame] arrays of one scenario (frames f0 .. f0 + F - 1)."""

    f0: int
    dt: float
    track_ids: np.ndarray  # [N]
    agent_type: np.ndarray  # [N] schema.VEHICLE / PEDESTRIAN
    agent_class: np.ndarray  # [N]
    present: np.ndarray  # [N, F]
    pos: np.ndarray  # [N, F, 2] (0 where absent)
    heading: np.ndarray  # [N, F] world box heading (rad; NaN where absent or unknown)
    vehicle_action: np.ndarray  # [N, F] VEHICLE_INTENTS index of the current action (None if absent)
    pedestrian_action: np.ndarray  # [N, F]
    intent: np.ndarray  # [N, F] class of the current action in the agent's vocabulary, or IGNORE
    lane: np.ndarray  # [N, F, 6]
    signal: np.ndarray  # [N, F, 5] schema.SIGNAL_COLUMNS (schema.SIGNAL_UNKNOWN where absent)
    lane_change: np.ndarray  # [N, F] bool
    turn: np.ndarray  # [N, F]
    cut_in: np.ndarray  # [N, F]


def _map_actions(scenario: str, rows: pd.DataFrame, vocabulary: Mapping[str, int], kind: str) -> np.ndarray:
    """Intent class per row; missing -> IGNORE; an unknown string raises."""
    actions = rows["action"]
    known = actions.isna() | actions.isin(list(vocabulary))
    if not known.all():
        bad = rows[~known].iloc[0]
        raise DataFormatError(Path(scenario), None, f"unknown {kind} action {bad['action']!r} "
                              f"(track {bad['track_id']}, frame {bad['frame']})", f"one of {tuple(vocabulary)}")
    return actions.map(lambda a: schema.IGNORE_INTENT if pd.isna(a) else vocabulary[a]).to_numpy(np.int64)


def _grid(scenario: str, rows: pd.DataFrame) -> _Grid:
    duplicated = rows.duplicated(["frame", "track_id"])
    if duplicated.any():
        bad = rows[duplicated].iloc[0]
        raise DataFormatError(Path(scenario), None, f"two rows for track {bad['track_id']} at frame {bad['frame']}",
                              "one row per (frame, track_id)")
    frames = rows[["frame", "t"]].drop_duplicates().sort_values("frame")
    f0 = int(frames["frame"].iloc[0])
    n_frames = int(frames["frame"].iloc[-1]) - f0 + 1
    steps = np.diff(frames["t"].to_numpy()) / np.diff(frames["frame"].to_numpy())
    dt = float(np.median(steps)) if len(steps) else float("nan")
    track_ids, agent = np.unique(rows["track_id"].to_numpy(dtype=str), return_inverse=True)
    frame = rows["frame"].to_numpy(np.int64) - f0
    n = len(track_ids)
    unknown = ~rows["agent_class"].isin(schema.AGENT_CLASSES)
    if unknown.any():
        bad = rows[unknown].iloc[0]
        raise DataFormatError(Path(scenario), None, f"unknown agent class {bad['agent_class']!r} (track "
                              f"{bad['track_id']}, frame {bad['frame']})", f"one of {schema.AGENT_CLASSES}")
    first = rows.groupby("track_id", sort=True).first()
    is_ped = (first["agent_type"] == "pedestrian").to_numpy()

    def dense(values: np.ndarray, fill: Any, dtype: Any) -> np.ndarray:
        out = np.full((n, n_frames) + values.shape[1:], fill, dtype=dtype)
        out[agent, frame] = values
        return out

    ped_rows = (rows["agent_type"] == "pedestrian").to_numpy()
    row_intent = np.full(len(rows), schema.IGNORE_INTENT, np.int64)
    row_intent[ped_rows] = _map_actions(scenario, rows[ped_rows], schema.PEDESTRIAN_ACTION_TO_INTENT, "pedestrian")
    row_intent[~ped_rows] = _map_actions(scenario, rows[~ped_rows], schema.VEHICLE_STATE_TO_INTENT, "vehicle")
    labelled = row_intent != schema.IGNORE_INTENT
    veh_in = np.where(~ped_rows & labelled, row_intent, schema.VEHICLE_NONE)  # observed one-hots: None
    ped_in = np.where(ped_rows & labelled, row_intent, schema.PEDESTRIAN_NONE)  # for the other type
    action = rows["action"].to_numpy(dtype=object)
    return _Grid(
        f0=f0,
        dt=dt,
        track_ids=track_ids,
        agent_type=np.where(is_ped, schema.PEDESTRIAN, schema.VEHICLE).astype(np.int64),
        agent_class=first["agent_class"].map(schema.AGENT_CLASS_INDEX).to_numpy(np.int64),
        present=dense(np.ones(len(rows), bool), False, bool),
        pos=dense(rows[["x", "y"]].to_numpy(np.float64), 0.0, np.float64),
        heading=dense(rows["heading"].to_numpy(np.float64), np.nan, np.float64),
        vehicle_action=dense(veh_in, schema.VEHICLE_NONE, np.int64),
        pedestrian_action=dense(ped_in, schema.PEDESTRIAN_NONE, np.int64),
        intent=dense(row_intent, schema.IGNORE_INTENT, np.int64),
        lane=dense(rows[list(schema.LANE_COLUMNS)].to_numpy(np.float32), -1.0, np.float32),
        signal=dense(rows[list(schema.SIGNAL_COLUMNS)].to_numpy(np.float32), schema.SIGNAL_UNKNOWN, np.float32),
        lane_change=dense(np.isin(action, LANE_CHANGE_STATES) & ~ped_rows, False, bool),
        turn=dense(np.isin(action, TURN_STATES) & ~ped_rows, False, bool),
        cut_in=dense(np.isin(action, CUT_IN_STATES) & ~ped_rows, False, bool),
    )


def _road_lookup(roads: pd.DataFrame, f0: int, n_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Road_Entrance_Exit markers as (positions [M, F, 2], last-sighting index [M, F]) on the agent
    grid's frames: entry [m, k] is the frame index of marker m's last sighting at or before frame k
    (-1 = not seen yet). Sightings before the grid's first frame count as seen at frame 0."""
    roads = roads.sort_values("frame", kind="stable")
    ids, marker = np.unique(roads["track_id"].to_numpy(dtype=str), return_inverse=True)
    frame = np.clip(roads["frame"].to_numpy(np.int64) - f0, 0, None)
    keep = frame < n_frames
    pos = np.zeros((len(ids), n_frames, 2), np.float32)
    seen = np.zeros((len(ids), n_frames), bool)
    pos[marker[keep], frame[keep]] = roads[["x", "y"]].to_numpy(np.float32)[keep]  # later sightings win
    seen[marker[keep], frame[keep]] = True
    last = np.maximum.accumulate(np.where(seen, np.arange(n_frames), -1), axis=1)
    return pos, last


def _road_positions(lookup: tuple[np.ndarray, np.ndarray], anchor: int) -> np.ndarray:
    """[R, 2] markers seen at or before the anchor, at their last sighting (sorted by track_id)."""
    pos, last = lookup
    seen = np.nonzero(last[:, anchor] >= 0)[0]
    return pos[seen, last[seen, anchor]]


# ------------------------------------------------------------------------------------ windows
def _scenario_windows(scenario: str, grid: _Grid, roads: pd.DataFrame, config: WindowConfig,
                      counts: Counter) -> list[SceneSample]:
    n_frames = grid.present.shape[1]
    roads_seen = _road_lookup(roads, grid.f0, n_frames)
    samples = []
    for anchor in range(config.obs_len - 1, n_frames - config.pred_len, config.stride):
        start, end = anchor - config.obs_len + 1, anchor + config.pred_len + 1  # window = [start, end)
        in_scene = grid.present[:, anchor]
        in_window = grid.present[:, start:end].any(1)
        target = grid.present[:, start:end].all(1)
        counts["windows"] += 1
        counts["agent-windows absent at the anchor"] += int((in_window & ~in_scene).sum())
        if not target.any():
            counts["windows without a target"] += 1
            continue
        sel = np.nonzero(in_scene)[0]
        tgt = target[sel]
        counts["context agent-windows"] += int((~tgt).sum())
        label_end = min(end + config.intent_horizon, n_frames)
        cut_in = grid.cut_in[sel, start:label_end].any(1)
        has_loss = tgt & ~cut_in
        counts["targets with a cut-in"] += int((tgt & cut_in).sum())
        fut_intent = np.full((len(sel), config.pred_len), schema.IGNORE_INTENT, np.int64)
        label_frames = np.arange(anchor + 1, end) + config.intent_horizon
        inside = label_frames < n_frames
        fut_intent[:, inside] = grid.intent[sel][:, label_frames[inside]]
        counts["future steps without an intention label"] += int((fut_intent[tgt] == schema.IGNORE_INTENT).sum())
        category = _categories(grid, sel, tgt, start, end, config)
        rare = (category[:, 2] | category[:, 3]).any()
        present = grid.present[sel]
        samples.append(SceneSample(
            scenario=scenario,
            anchor_frame=grid.f0 + anchor,
            dt=grid.dt,
            obs_pos=grid.pos[sel, start : anchor + 1].astype(np.float32),
            obs_valid=present[:, start : anchor + 1].copy(),
            obs_vehicle_action=grid.vehicle_action[sel, start : anchor + 1],
            obs_pedestrian_action=grid.pedestrian_action[sel, start : anchor + 1],
            obs_lane=grid.lane[sel, start : anchor + 1],
            obs_signal=grid.signal[sel, start : anchor + 1],
            fut_pos=grid.pos[sel, anchor + 1 : end].astype(np.float32),
            fut_valid=present[:, anchor + 1 : end].copy(),
            fut_intent=fut_intent,
            agent_type=grid.agent_type[sel],
            agent_class=grid.agent_class[sel],
            is_target=tgt,
            has_loss=has_loss,
            category=category,
            road_pos=_road_positions(roads_seen, anchor),
            track_ids=tuple(grid.track_ids[sel].tolist()),
            oversample_weight=config.rare_oversample if rare else 1.0,
            last_heading=grid.heading[sel, anchor].astype(np.float32),
        ))
        counts["targets"] += int(tgt.sum())
    return samples


def _categories(grid: _Grid, sel: np.ndarray, target: np.ndarray, start: int, end: int,
                config: WindowConfig) -> np.ndarray:
    """[A, 4] pedestrian / moving vehicle / lane change / turn flags (targets only)."""
    vehicle = target & (grid.agent_type[sel] == schema.VEHICLE)
    path = grid.pos[sel, start:end]
    travelled = np.linalg.norm(path - path[:, :1], axis=-1).max(1)
    return np.stack([
        target & (grid.agent_type[sel] == schema.PEDESTRIAN),
        vehicle & (travelled >= config.moving_min_distance),
        vehicle & grid.lane_change[sel, start:end].any(1),
        vehicle & grid.turn[sel, start:end].any(1),
    ], axis=1)


def build_samples(
    tracks: pd.DataFrame,
    road_points: pd.DataFrame,
    config: WindowConfig,
    scenarios: Iterable[str] | None = None,
    label: str = "",
) -> list[SceneSample]:
    """Windows of ``scenarios`` (default: all in ``tracks``) in scenario then anchor order.

    ``road_points`` has columns scenario, frame, track_id, x, y (may be empty). Every filter's drop
    count is logged at INFO, one line each, prefixed with ``label`` (e.g. the split name).
    """
    names = sorted(tracks["scenario"].unique()) if scenarios is None else list(scenarios)
    by_scenario = dict(tuple(tracks.groupby("scenario", sort=False)))
    roads_by_scenario = dict(tuple(road_points.groupby("scenario", sort=False)))
    empty_roads = road_points.iloc[:0]
    counts: Counter = Counter()
    samples: list[SceneSample] = []
    for name in names:
        rows = by_scenario.get(name)
        if rows is None:
            counts["scenarios without agents"] += 1
            continue
        grid = _grid(name, rows)
        if grid.present.shape[1] < config.length:
            counts["scenarios shorter than one window"] += 1
            continue
        samples += _scenario_windows(name, grid, roads_by_scenario.get(name, empty_roads), config, counts)
    prefix = f"[{label}] " if label else ""
    log.info("%s%d scenarios -> %d candidate windows -> %d windows, %d targets", prefix, len(names),
             counts["windows"], len(samples), counts["targets"])
    log.info("%sscenarios without agents (no window): %d", prefix, counts["scenarios without agents"])
    log.info("%sscenarios shorter than %d frames (no window): %d", prefix, config.length,
             counts["scenarios shorter than one window"])
    log.info("%swindows dropped, no agent present in all %d frames: %d", prefix, config.length,
             counts["windows without a target"])
    log.info("%sagent-windows left out, in the window but absent at the last observed frame: %d", prefix,
             counts["agent-windows absent at the anchor"])
    log.info("%sagent-windows kept as context only (not in all %d frames, not scored): %d", prefix,
             config.length, counts["context agent-windows"])
    log.info("%stargets with no loss (cut-in within their window): %d", prefix, counts["targets with a cut-in"])
    log.info("%starget future steps without an intention label (IGNORE_INTENT): %d", prefix,
             counts["future steps without an intention label"])
    return samples
