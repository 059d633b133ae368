"""ETH/UCY pedestrian trajectories with the S-GAN / Social-STGCNN windowing.

Files are ``frame<TAB>ped<TAB>x<TAB>y`` (world metres, one annotation every 10 video frames, i.e.
2.5 Hz); ``<root>/<split>/{train,val,test}/*.txt`` is the leave-one-scene-out layout
(``../shared/data/ethucy/SOURCE.md``). The reader is strict: every malformed line raises
:class:`~loki_exp.data.errors.DataFormatError` naming the file and line, nothing is skipped.

Windowing reproduces ``TrajectoryDataset`` of the S-GAN and Social-STGCNN code, because the
published numbers are computed on exactly those windows:

* each file is windowed on its own; a window is ``obs_len + pred_len`` consecutive *unique frame
  ids* (not a fixed time span: a few files jump 60/70 frames), slid by ``skip``;
* a pedestrian is a target only if it has a row in every frame of the window (no padding);
* a window is kept only if it has more than ``min_ped`` targets (``min_ped=1`` drops lone walkers);
* coordinates are rounded to 4 decimals as the original does.

With ``context_agents=True`` pedestrians present at the last observed frame but not in all
frames are kept as non-target context (partial ``obs_valid``), which the original cannot do.
Every drop is counted and logged.
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pandas as pd

from loki_exp.data import schema
from loki_exp.data.batch import SceneSample
from loki_exp.data.cache import cached, file_fingerprints
from loki_exp.data.errors import DataFormatError, read_utf8
from loki_exp.data.schema import ETHUCY_SPLITS

log = logging.getLogger(__name__)

ETHUCY_DT = 0.4  # 2.5 Hz
_FIELDS = ("frame", "ped", "x", "y")
#: Metres: the five scenes span tens of metres; beyond this a value is a unit or parsing error.
MAX_COORDINATE_M = 1e4


def read_trajectory_file(path: Path) -> pd.DataFrame:
    """The tracks table (:data:`schema.TRACK_COLUMNS`) of one ``frame ped x y`` file.

    Frame and pedestrian ids are written as floats (``10.0``) and must be integral; x, y finite.
    A (frame, ped) pair may occur once only; |x|, |y| <= :data:`MAX_COORDINATE_M`.
    """
    path = Path(path)
    rows: list[tuple[int, int, float, float]] = []
    seen: dict[tuple[int, int], int] = {}
    lines = read_utf8(path).split("\n")  # strict: non-UTF-8 bytes are a DataFormatError with their line
    if lines[-1] == "":
        lines.pop()  # the final newline
    for lineno, line in enumerate(lines, start=1):
        parts = line.rstrip("\r\n").split("\t")
        if len(parts) != 4:
            raise DataFormatError(
                path, lineno, f"{len(parts)} tab-separated fields in {line.rstrip()!r}",
                "4 fields frame<TAB>ped<TAB>x<TAB>y",
            )
        values = []
        for name, text in zip(_FIELDS, parts):
            try:
                value = float(text)
            except ValueError:
                raise DataFormatError(path, lineno, f"{name} = {text!r}", "a number") from None
            if not math.isfinite(value):
                raise DataFormatError(path, lineno, f"{name} = {text!r}", "a finite number")
            values.append(value)
        frame, ped, x, y = values
        for name, value in (("x", x), ("y", y)):
            if abs(value) > MAX_COORDINATE_M:
                raise DataFormatError(path, lineno, f"{name} = {value!r} outside the physical range",
                                      f"|{name}| <= {MAX_COORDINATE_M:g} m")
        if frame != int(frame) or ped != int(ped) or frame < 0:
            raise DataFormatError(
                path, lineno, f"frame = {parts[0]!r}, ped = {parts[1]!r}", "non-negative integer frame and ped ids"
            )
        key = (int(frame), int(ped))
        if key in seen:
            raise DataFormatError(
                path, lineno, f"pedestrian {key[1]} again in frame {key[0]} (first on line {seen[key]})",
                "one row per pedestrian and frame",
            )
        seen[key] = lineno
        rows.append((key[0], key[1], x, y))
    if not rows:
        raise DataFormatError(path, None, "an empty file", "lines frame<TAB>ped<TAB>x<TAB>y")
    raw = pd.DataFrame(rows, columns=list(_FIELDS))
    table = pd.DataFrame(
        {
            "scenario": path.stem,
            "frame": raw["frame"].astype(np.int64),
            "t": np.nan,  # set from the unique-frame ordinal below
            "track_id": raw["ped"].astype(np.int64).astype(str),
            "agent_class": "Pedestrian",
            "agent_type": "pedestrian",
            "x": raw["x"].astype(np.float64),
            "y": raw["y"].astype(np.float64),
            "heading": np.nan,
            "length": np.nan,
            "width": np.nan,
            "action": None,
            **{col: -1.0 for col in schema.LANE_COLUMNS},
            **dict(zip(schema.SIGNAL_COLUMNS, schema.SIGNAL_UNKNOWN)),  # no ego, no lights, no lanes
        }
    )
    ordinal = np.unique(table["frame"].to_numpy(), return_inverse=True)[1]
    table["t"] = ordinal * ETHUCY_DT  # the original treats consecutive unique frames as 0.4 s apart
    return table.loc[:, list(schema.TRACK_COLUMNS)]


@dataclass(frozen=True)
class EthUcyWindows:
    """The windowing settings of the S-GAN / Social-STGCNN TrajectoryDataset (module docstring):
    ``obs_len`` + ``pred_len`` unique frames slid by ``skip``, windows with more than ``min_ped``
    targets kept, and with ``context_agents`` the partially observed pedestrians as context."""

    obs_len: int = 8
    pred_len: int = 12
    skip: int = 1
    min_ped: int = 1
    context_agents: bool = False


@dataclass
class WindowStats:
    """What the windowing kept and dropped, for the log and the tests."""

    windows: int = 0
    targets: int = 0
    dropped_windows_few_peds: int = 0  # windows with <= min_ped full pedestrians
    dropped_partial_peds: int = 0  # pedestrian instances present in part of a window only


def scene_windows(
    table: pd.DataFrame, settings: EthUcyWindows = EthUcyWindows(), stats: WindowStats | None = None
) -> list[SceneSample]:
    """SceneSamples of one file's tracks table; see the module docstring for the rules."""
    stats = stats if stats is not None else WindowStats()
    obs_len, min_ped = settings.obs_len, settings.min_ped
    seq_len = obs_len + settings.pred_len
    scenario = str(table["scenario"].iloc[0])
    frames, frame_idx = np.unique(table["frame"].to_numpy(), return_inverse=True)
    peds, ped_idx = np.unique(table["track_id"].astype(np.int64).to_numpy(), return_inverse=True)
    present = np.zeros((len(frames), len(peds)), dtype=bool)
    present[frame_idx, ped_idx] = True
    xy = np.zeros((len(frames), len(peds), 2), dtype=np.float64)
    xy[frame_idx, ped_idx] = np.round(table[["x", "y"]].to_numpy(), 4)
    counts = np.concatenate([np.zeros((1, len(peds)), int), np.cumsum(present, axis=0)])
    samples = []
    for start in range(0, len(frames) - seq_len + 1, settings.skip):
        stop = start + seq_len
        in_window = counts[stop] - counts[start]
        full = in_window == seq_len
        partial = (in_window > 0) & ~full
        if full.sum() <= min_ped:
            stats.dropped_windows_few_peds += 1
            stats.dropped_partial_peds += int(partial.sum())
            continue
        context = partial & present[start + obs_len - 1] if settings.context_agents else np.zeros_like(partial)
        stats.dropped_partial_peds += int((partial & ~context).sum())
        agents = np.flatnonzero(full | context)  # sorted by pedestrian id, as the original
        samples.append(
            _window_sample(
                scenario, int(frames[start + obs_len - 1]), xy[start:stop, agents], present[start:stop, agents],
                full[agents], peds[agents], obs_len,
            )
        )
        stats.windows += 1
        stats.targets += int(full.sum())
    return samples


def _window_sample(
    scenario: str, anchor_frame: int, xy: np.ndarray, present: np.ndarray, target: np.ndarray,
    ped_ids: np.ndarray, obs_len: int,
) -> SceneSample:
    """One window ([T, A] arrays from the dense frame x pedestrian grid) as a SceneSample."""
    pos = np.where(present[..., None], xy, 0.0).transpose(1, 0, 2).astype(np.float32)  # [A, T, 2]
    valid = present.T
    num_agents, seq_len = valid.shape
    pred_len = seq_len - obs_len
    category = np.zeros((num_agents, len(schema.CATEGORIES)), dtype=bool)
    category[:, schema.CATEGORIES.index("pedestrian")] = True
    return SceneSample(
        scenario=scenario,
        anchor_frame=anchor_frame,
        dt=ETHUCY_DT,
        obs_pos=pos[:, :obs_len],
        obs_valid=valid[:, :obs_len].copy(),
        obs_vehicle_action=np.full((num_agents, obs_len), schema.VEHICLE_NONE, dtype=np.int64),
        obs_pedestrian_action=np.full((num_agents, obs_len), schema.PEDESTRIAN_NONE, dtype=np.int64),
        obs_lane=np.full((num_agents, obs_len, len(schema.LANE_COLUMNS)), -1.0, dtype=np.float32),
        fut_pos=pos[:, obs_len:],
        fut_valid=valid[:, obs_len:].copy(),
        fut_intent=np.full((num_agents, pred_len), schema.IGNORE_INTENT, dtype=np.int64),
        agent_type=np.full(num_agents, schema.PEDESTRIAN, dtype=np.int64),
        agent_class=np.full(num_agents, schema.AGENT_CLASS_INDEX["Pedestrian"], dtype=np.int64),
        is_target=target.copy(),
        has_loss=target.copy(),
        category=category,
        road_pos=np.zeros((0, 2), dtype=np.float32),
        track_ids=tuple(str(p) for p in ped_ids),
    )


class EthUcySource:
    """SampleSource of one leave-one-scene-out split (``eth``, ``hotel``, ``univ``, ``zara1``, ``zara2``)."""

    def __init__(
        self, root: str | Path, split: str, windows: EthUcyWindows | Mapping[str, Any] = EthUcyWindows(),
        cache_dir: str | Path | None = None,
    ) -> None:
        if split not in ETHUCY_SPLITS:
            raise ValueError(f"unknown ETH/UCY split {split!r}; expected one of {ETHUCY_SPLITS}")
        self.root = Path(root)
        self.split = split
        self.windows = windows if isinstance(windows, EthUcyWindows) else EthUcyWindows(**windows)
        self.cache_dir = None if cache_dir is None else Path(cache_dir)

    def files(self, part: str) -> list[Path]:
        """The ``.txt`` files of ``part`` (train, val or test), sorted; an error if there are none."""
        folder = self.root / self.split / part
        files = sorted(folder.glob("*.txt"))
        if not files:
            raise FileNotFoundError(f"no ETH/UCY files in {folder}; set paths.ethucy_dir (see SOURCE.md)")
        return files

    def load(self, split: str) -> list[SceneSample]:
        """Windows of ``split`` over all its files, through the sample cache when ``cache_dir`` is set."""
        files = self.files(split)
        if self.cache_dir is None:
            return self._build(files, split)
        key_parts = {
            "reader": "ethucy", "split": self.split, "part": split, "files": file_fingerprints(files),
            **asdict(self.windows),
        }
        return cached(key_parts, lambda: self._build(files, split), self.cache_dir, name=f"ethucy_{self.split}_{split}")

    def _build(self, files: list[Path], split: str) -> list[SceneSample]:
        stats = WindowStats()
        samples: list[SceneSample] = []
        for path in files:
            samples += scene_windows(read_trajectory_file(path), self.windows, stats)
        log.info(
            "ethucy %s/%s: %d windows, %d target pedestrians from %d files; dropped %d windows with <= %d "
            "full pedestrians and %d partial pedestrian instances",
            self.split, split, stats.windows, stats.targets, len(files), stats.dropped_windows_few_peds,
            self.windows.min_ped, stats.dropped_partial_peds,
        )
        return samples
