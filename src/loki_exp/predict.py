"""``python -m loki_exp.predict SCENARIO_DIR``: forecasts for one raw LOKI-format scenario folder.

The data take the framework's one path: the LOKI reader (:func:`~loki_exp.data.loki.load_scenes`)
reads the folder into the world-frame tracks table, the window builder's grid
(:mod:`loki_exp.data.windows`) cuts the 3 s of history before each anchor frame into a
:class:`~loki_exp.data.batch.SceneSample`, :func:`~loki_exp.data.batch.collate_scenes` makes the
scene graph and the model's ``predict`` gives N samples plus the most likely (N = 1, z = 0) future
of every agent present at the anchor. Unlike training windows, a prediction window needs no future:
the last frame of a folder is an anchor too.

The model comes from a run folder (``--run``), a checkpoint (``--checkpoint``: a Lightning
checkpoint inside a run folder, or a bundle folder), or, by default, the model bundled with the
package (:mod:`loki_exp.pretrained`): weights only, with the run's composed model config and a card
(training command, test metrics). ``python -m loki_exp.predict bundle RUN_DIR`` (``make bundle
RUN=...``) rebuilds a bundle from any finished run, whatever its architecture, since the model is
rebuilt from the config the run recorded.

Output (:func:`predict_scenario`, ``--out``), coordinates in the world frame and metres of
``load_tracks``' ``x``, ``y``::

    {"scenario", "model", "checkpoint", "dt", "predictions": [{"anchor_frame", "agents": [
        {"track_id", "agent_class", "agent_type", "history": [[x, y] x T_obs] (null where absent),
         "samples": [[[x, y] x T_fut] x N], "most_likely": [[x, y] x T_fut],
         "intention": {"classes": [...], "probs": [[p, ...] x T_fut]} (null without intention heads)}]}]}

Samples are drawn from torch's generator seeded with ``seed`` before the first batch of anchors
(the caller's global random state is left untouched); for one anchor they equal
``model.predict(batch, N)`` right after ``torch.manual_seed(seed)`` on the same window.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import hashlib
import json
import logging
import os
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch
import yaml
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from loki_exp import pretrained
from loki_exp.data import schema, windows
from loki_exp.data.batch import Forecast, SceneSample, collate_scenes
from loki_exp.data.errors import DataFormatError
from loki_exp.data.loki import SCENARIO_RE, LokiTables, load_scenes
from loki_exp.data.windows import WindowConfig
from loki_exp.metric_keys import metric_key, setting
from loki_exp.models.base import ForecastModel

log = logging.getLogger(__name__)

BUNDLE_ROOT = pretrained.ROOT
DEFAULT_BUNDLE = "ours_ic_sg"
WEIGHTS_FILE, CONFIG_FILE, CARD_FILE, README_FILE = "weights.pt", "config.yaml", "card.json", "README.md"
MAX_BUNDLE_BYTES = 10 * 2**20  # the limit for a model shipped inside the package
ANCHORS_PER_BATCH = 32  # anchors predicted in one model call (as many scenes as a training batch)
#: test metrics a bundle's README shows, as (samples, metric name) (all scalar test keys are in its card.json)
README_METRICS = ((1, "ADE"), (1, "FDE"), (20, "minADE"), (20, "minFDE"))
AGENT_TYPE_NAMES = {schema.VEHICLE: "vehicle", schema.PEDESTRIAN: "pedestrian"}


class PredictError(ValueError):
    """Input that cannot be predicted on (folder, anchor, model or checkpoint); the message says
    what was found and what was expected."""


# ---------------------------------------------------------------------------------- the model
@dataclass
class Predictor:
    """A model in eval mode with the data settings it was trained with."""

    model: ForecastModel
    windows: WindowConfig
    agent_radius: float
    road_radius: float
    name: str  # the run's experiment name, e.g. ours_ic_sg
    checkpoint: str  # where the weights came from


def prediction_config(cfg: DictConfig) -> dict[str, Any]:
    """What prediction needs of a run's composed config: the model node (resolved, so it stays valid
    for any architecture the run had), the window lengths and graph radii, the run's name and seed."""
    window_node = OmegaConf.select(cfg, "data.windows")
    if window_node is None:
        raise PredictError("the run's config has no data.windows; expected the config of a LOKI-format run")
    config = {
        "name": str(cfg.get("experiment_name") or cfg.model.get("_target_", "model")),
        "seed": int(cfg.get("seed", 0)),
        "model": OmegaConf.to_container(cfg.model, resolve=True),
        "windows": OmegaConf.to_container(window_node, resolve=True),
        "agent_radius": float(OmegaConf.select(cfg, "data.agent_radius", default=20.0)),
        "road_radius": float(OmegaConf.select(cfg, "data.road_radius", default=35.0)),
    }
    WindowConfig.from_mapping(config["windows"])  # fail here, not at the first prediction
    return config


def read_weights(path: Path) -> dict[str, torch.Tensor]:
    """The model's state dict from a bundle's weights file or a Lightning checkpoint (its ``model.``
    entries), loaded with ``weights_only=True`` (no code from the file is run)."""
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # torch raises unpickling, zip and runtime errors for a foreign file
        raise PredictError(f"{path}: not a PyTorch checkpoint or weights file ({type(err).__name__}: "
                           f"{str(err).splitlines()[0] if str(err) else ''})") from None
    if isinstance(payload, dict) and isinstance(payload.get("state_dict"), dict):  # Lightning checkpoint
        payload = {k[len("model."):]: v for k, v in payload["state_dict"].items() if k.startswith("model.")}
        if not payload:
            raise PredictError(f"{path}: a Lightning checkpoint without model.* weights; "
                               "expected a checkpoint of loki_exp's ForecastSystem")
    if not isinstance(payload, dict) or not payload or not all(isinstance(v, torch.Tensor) for v in payload.values()):
        raise PredictError(f"{path}: holds no state dict of tensors; expected model weights or a Lightning checkpoint")
    return payload


def build_predictor(config: dict[str, Any], state: dict[str, torch.Tensor], checkpoint: str) -> Predictor:
    """Instantiate the config's model and load ``state`` strictly: weights of another architecture fail."""
    model = instantiate(OmegaConf.create(config["model"]))
    if not isinstance(model, ForecastModel):
        raise PredictError(f"the model config built a {type(model).__name__}; expected a ForecastModel")
    expected = model.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    shapes = sorted(k for k in set(expected) & set(state) if expected[k].shape != state[k].shape)
    if missing or unexpected or shapes:
        first = lambda keys: f"{len(keys)} (e.g. {', '.join(keys[:3])})" if keys else "0"
        raise PredictError(f"{checkpoint} does not match the model of its config ({config['model'].get('_target_')}): "
                           f"missing weights {first(missing)}, unexpected weights {first(unexpected)}, "
                           f"other shapes {first(shapes)}; was it trained with another architecture?")
    model.load_state_dict(state, strict=True)
    model.eval()
    return Predictor(model=model, windows=WindowConfig.from_mapping(config["windows"]),
                     agent_radius=config["agent_radius"], road_radius=config["road_radius"],
                     name=config["name"], checkpoint=checkpoint)


def _run_config(run_dir: Path) -> DictConfig:
    from loki_exp.evaluate import load_run_config  # Lightning-heavy import, only for run folders

    try:
        return load_run_config(run_dir)
    except FileNotFoundError as err:
        raise PredictError(str(err)) from None


def _run_parts(run_dir: Path, which: str) -> tuple[dict[str, Any], Path]:
    """A run folder's prediction config and its ``best`` / ``last`` / given checkpoint."""
    from loki_exp.evaluate import find_checkpoint

    if not run_dir.is_dir():
        raise PredictError(f"{run_dir}: no such run folder")
    config = prediction_config(_run_config(run_dir))
    try:
        return config, find_checkpoint(run_dir, which)
    except FileNotFoundError as err:
        raise PredictError(str(err)) from None


def load_run(run_dir: str | Path, which: str = "best") -> Predictor:
    """The model of a finished run, rebuilt from the config the run recorded."""
    config, checkpoint = _run_parts(Path(run_dir), which)
    return build_predictor(config, read_weights(checkpoint), str(checkpoint))


def load_bundle(folder: str | Path) -> Predictor:
    """A bundle folder: ``weights.pt`` (state dict) and ``config.yaml`` (:func:`prediction_config`)."""
    folder = Path(folder)
    weights, config_file = folder / WEIGHTS_FILE, folder / CONFIG_FILE
    if not weights.is_file() or not config_file.is_file():
        raise PredictError(f"{folder}: not a model bundle; expected {WEIGHTS_FILE} and {CONFIG_FILE} in it "
                           f"(rebuild with: python -m loki_exp.predict bundle RUN_DIR)")
    config = yaml.safe_load(config_file.read_text())
    if not isinstance(config, dict) or not {"model", "windows", "name"} <= set(config):
        raise PredictError(f"{config_file}: expected keys name, model, windows, agent_radius, road_radius")
    return build_predictor(config, read_weights(weights), str(weights))


def load_checkpoint(path: str | Path) -> Predictor:
    """A bundle folder (or its weights.pt), or a Lightning checkpoint in RUN_DIR/checkpoints/."""
    path = Path(path)
    if path.is_dir():
        return load_bundle(path)
    if not path.is_file():
        raise PredictError(f"{path}: no such checkpoint")
    if (path.parent / CONFIG_FILE).is_file() and path.name == WEIGHTS_FILE:
        return load_bundle(path.parent)
    run_dir = path.parent.parent
    if not (run_dir / ".hydra" / "config.yaml").is_file():
        read_weights(path)  # a foreign file is reported as such before the missing config
        raise PredictError(f"{path}: no run config at {run_dir / '.hydra' / 'config.yaml'}; expected a checkpoint "
                           "in RUN_DIR/checkpoints/ of a loki_exp run, or a bundle folder")
    return build_predictor(prediction_config(_run_config(run_dir)), read_weights(path), str(path))


def load_predictor(run: str | Path | None = None, checkpoint: str | Path | None = None) -> Predictor:
    """``run`` or ``checkpoint`` (not both); the bundled :data:`DEFAULT_BUNDLE` when neither is given."""
    if run is not None and checkpoint is not None:
        raise PredictError("give a run folder or a checkpoint, not both")
    if run is not None:
        return load_run(run)
    if checkpoint is not None:
        return load_checkpoint(checkpoint)
    return load_bundle(BUNDLE_ROOT / DEFAULT_BUNDLE)


# ---------------------------------------------------------------------------------- the data
def read_scenario(path: str | Path) -> tuple[str, LokiTables]:
    """One scenario folder read by the project's reader (which walks a root of scenario folders):
    the reader is pointed at a temporary root holding only a link to ``path``."""
    path = Path(path)
    if not path.is_dir():
        raise PredictError(f"{path}: no such scenario folder")
    if any(SCENARIO_RE.fullmatch(p.name) for p in path.iterdir() if p.is_dir()):
        raise PredictError(f"{path}: a folder of scenarios; expected one scenario folder such as "
                           f"{next(p for p in sorted(path.iterdir()) if SCENARIO_RE.fullmatch(p.name))}")
    link_name = path.name if SCENARIO_RE.fullmatch(path.name) else "scenario_000"
    with tempfile.TemporaryDirectory(prefix="loki-predict-") as tmp:
        link = Path(tmp) / link_name
        link.symlink_to(path.resolve(), target_is_directory=True)
        try:
            tables = load_scenes(tmp)
        except DataFormatError as err:  # name the user's files, not the temporary link
            where = path / err.path.relative_to(link) if err.path.is_relative_to(link) else err.path
            raise DataFormatError(where, err.line, err.found, err.expected) from None
    return link_name, tables


@dataclass
class ObservedWindow:
    """The model input at one anchor, plus the exact float64 history of the tracks table."""

    sample: SceneSample
    history: np.ndarray  # [A, T_obs, 2] world metres, NaN where the agent is absent
    agent_class: tuple[str, ...]
    agent_type: tuple[str, ...]


def anchor_indices(anchor: str | int, f0: int, n_frames: int, obs_len: int, scenario: str) -> list[int]:
    """Grid indices of the requested anchors: ``last``, ``all`` (every frame with ``obs_len - 1``
    frames before it) or a frame ordinal of the folder."""
    first = obs_len - 1
    if anchor == "all":
        return list(range(first, n_frames))
    if anchor == "last":
        return [n_frames - 1]
    try:
        frame = int(anchor)
    except (TypeError, ValueError):
        raise PredictError(f"anchor {anchor!r}: expected a frame number, 'last' or 'all'") from None
    if not f0 + first <= frame <= f0 + n_frames - 1:
        raise PredictError(f"anchor frame {frame} of {scenario}: expected a frame from {f0 + first} to "
                           f"{f0 + n_frames - 1} (one with {first} frames of history before it)")
    return [frame - f0]


def observed_windows(tables: LokiTables, scenario: str, config: WindowConfig, anchor: str | int = "last",
                     source: str | Path | None = None) -> list[ObservedWindow]:
    """Prediction windows of ``scenario``: every agent present at the anchor, its ``obs_len`` frames of
    history (the window builder's grid: same positions, actions, lane flags, road nodes), and the
    future where the folder has it (for plots; no model reads it)."""
    where = source or scenario
    frames = tables.frames[tables.frames["scenario"] == scenario]
    rows = tables.tracks[tables.tracks["scenario"] == scenario]
    if len(frames) < config.obs_len:
        raise PredictError(f"{where}: {len(frames)} frames; a prediction needs at least {config.obs_len} "
                           f"(the {config.obs_len} observed frames of the model's history)")
    if rows.empty:
        raise PredictError(f"{where}: no agent boxes in any frame; nothing to predict")
    grid = windows._grid(scenario, rows)
    n_frames = grid.present.shape[1]
    if n_frames < config.obs_len:
        raise PredictError(f"{where}: agents in {n_frames} consecutive frames; a prediction needs at least "
                           f"{config.obs_len} (the {config.obs_len} observed frames of the model's history)")
    indices = anchor_indices(anchor, grid.f0, n_frames, config.obs_len, str(where))  # the grid's last frame has agents
    roads = windows._road_lookup(tables.road_points[tables.road_points["scenario"] == scenario], grid.f0, n_frames)
    class_names = np.array(schema.AGENT_CLASSES)
    out = []
    for k in indices:
        sel = np.nonzero(grid.present[:, k])[0]
        if not len(sel):
            if anchor == "all":
                continue
            raise PredictError(f"{where}: no agent present at frame {grid.f0 + k}; nothing to predict")
        obs = slice(k - config.obs_len + 1, k + 1)
        known = min(config.pred_len, n_frames - k - 1)  # future frames the folder has
        fut_pos = np.zeros((len(sel), config.pred_len, 2), np.float32)
        fut_valid = np.zeros((len(sel), config.pred_len), bool)
        fut_pos[:, :known] = grid.pos[sel, k + 1 : k + 1 + known]
        fut_valid[:, :known] = grid.present[sel, k + 1 : k + 1 + known]
        obs_valid = grid.present[sel, obs]
        is_target = obs_valid.all(1) & fut_valid.all(1)
        sample = SceneSample(
            scenario=scenario, anchor_frame=grid.f0 + k, dt=grid.dt,
            obs_pos=grid.pos[sel, obs].astype(np.float32), obs_valid=obs_valid,
            obs_vehicle_action=grid.vehicle_action[sel, obs], obs_pedestrian_action=grid.pedestrian_action[sel, obs],
            obs_lane=grid.lane[sel, obs], obs_signal=grid.signal[sel, obs],
            fut_pos=fut_pos, fut_valid=fut_valid,
            fut_intent=np.full((len(sel), config.pred_len), schema.IGNORE_INTENT, np.int64),
            agent_type=grid.agent_type[sel], agent_class=grid.agent_class[sel],
            is_target=is_target, has_loss=np.zeros(len(sel), bool),
            category=np.zeros((len(sel), len(schema.CATEGORIES)), bool),
            road_pos=windows._road_positions(roads, k), track_ids=tuple(grid.track_ids[sel].tolist()),
            last_heading=grid.heading[sel, k].astype(np.float32),
        )
        out.append(ObservedWindow(
            sample=sample,
            history=np.where(obs_valid[..., None], grid.pos[sel, obs], np.nan),
            agent_class=tuple(class_names[grid.agent_class[sel]].tolist()),
            agent_type=tuple(AGENT_TYPE_NAMES[int(t)] for t in grid.agent_type[sel]),
        ))
    return out


# ------------------------------------------------------------------------------- forecasting
@dataclass
class AnchorForecast:
    """One anchor's window and what the model predicted for it (numpy, world metres)."""

    window: ObservedWindow
    samples: np.ndarray  # [N, A, T_fut, 2]
    most_likely: np.ndarray  # [A, T_fut, 2]
    vehicle_probs: np.ndarray | None  # [A, T_fut, 8] of the most likely forecast
    pedestrian_probs: np.ndarray | None  # [A, T_fut, 5]


@dataclass
class ScenarioForecast:
    """Every requested anchor of one scenario folder; :meth:`to_json` is the documented output."""

    scenario: str
    predictor: Predictor
    anchors: list[AnchorForecast]

    def to_json(self) -> dict[str, Any]:
        dt = self.anchors[0].window.sample.dt
        return {
            "scenario": self.scenario, "model": self.predictor.name, "checkpoint": self.predictor.checkpoint,
            "dt": round(float(dt), 9), "predictions": [_anchor_json(a) for a in self.anchors],
        }

    def anchor(self, frame: int | None = None) -> AnchorForecast:
        """The forecast at ``frame`` (default: the last anchor)."""
        if frame is None:
            return self.anchors[-1]
        for item in self.anchors:
            if item.window.sample.anchor_frame == frame:
                return item
        raise PredictError(f"frame {frame} is not among the predicted anchors "
                           f"{[a.window.sample.anchor_frame for a in self.anchors]}")

    def plot(self, frame: int | None = None):
        """Bird's-eye view of one anchor (:func:`loki_exp.viz.plot_scene`): history, the N samples,
        the most likely future (bold), ground truth where the folder has it, road nodes."""
        from loki_exp.viz import TYPE_COLOURS, plot_scene

        item = self.anchor(frame)
        sample = item.window.sample
        batch = collate_scenes([sample], self.predictor.agent_radius, self.predictor.road_radius)
        title = (f"{self.scenario}, frame {sample.anchor_frame}: {self.predictor.name}, "
                 f"N = {item.samples.shape[0]} (bold: most likely)")
        fig = plot_scene(batch, Forecast(traj=torch.from_numpy(item.samples)), 0, title=title)
        ax = fig.axes[0]
        for a, kind in enumerate(sample.agent_type):
            ax.plot(item.most_likely[a, :, 0], item.most_likely[a, :, 1], "-", lw=2.2,
                    color=TYPE_COLOURS.get(int(kind), "tab:grey"))
        return fig


def _own_type_probs(item: AnchorForecast, a: int) -> dict[str, Any] | None:
    is_vehicle = int(item.window.sample.agent_type[a]) == schema.VEHICLE
    probs = item.vehicle_probs if is_vehicle else item.pedestrian_probs
    if probs is None:
        return None
    classes = schema.VEHICLE_INTENTS if is_vehicle else schema.PEDESTRIAN_INTENTS
    return {"classes": list(classes), "probs": probs[a].tolist()}


def _anchor_json(item: AnchorForecast) -> dict[str, Any]:
    w = item.window
    agents = []
    for a, track_id in enumerate(w.sample.track_ids):
        history = [None if np.isnan(p).any() else p.tolist() for p in w.history[a]]
        agents.append({
            "track_id": track_id, "agent_class": w.agent_class[a], "agent_type": w.agent_type[a],
            "history": history, "samples": item.samples[:, a].tolist(), "most_likely": item.most_likely[a].tolist(),
            "intention": _own_type_probs(item, a),
        })
    return {"anchor_frame": int(w.sample.anchor_frame), "agents": agents}


def _softmax(logits: torch.Tensor | None) -> np.ndarray | None:
    return None if logits is None else logits[0].softmax(-1).numpy()


def forecast_windows(predictor: Predictor, items: Sequence[ObservedWindow], num_samples: int = 20,
                     seed: int = 0) -> list[AnchorForecast]:
    """``model.predict`` with N = ``num_samples`` then N = 1 on batches of :data:`ANCHORS_PER_BATCH`
    anchors; the generator is seeded once (see the module docstring), the caller's state restored."""
    if num_samples < 1:
        raise PredictError(f"samples={num_samples}; expected at least 1")
    out: list[AnchorForecast] = []
    with torch.random.fork_rng(devices=[]), torch.no_grad():
        torch.manual_seed(seed)
        for start in range(0, len(items), ANCHORS_PER_BATCH):
            chunk = items[start : start + ANCHORS_PER_BATCH]
            batch = collate_scenes([w.sample for w in chunk], predictor.agent_radius, predictor.road_radius)
            many = predictor.model.predict(batch, num_samples)
            one = predictor.model.predict(batch, 1)
            offset = 0
            for w in chunk:
                agents = slice(offset, offset + w.sample.num_agents)
                offset = agents.stop
                out.append(AnchorForecast(
                    window=w,
                    samples=many.traj[:, agents].numpy(),
                    most_likely=one.traj[0, agents].numpy(),
                    vehicle_probs=_softmax(None if one.vehicle_intent_logits is None else one.vehicle_intent_logits[:, agents]),
                    pedestrian_probs=_softmax(None if one.pedestrian_intent_logits is None
                                              else one.pedestrian_intent_logits[:, agents]),
                ))
    return out


def forecast_scenario(path: str | Path, predictor: Predictor, anchor: str | int = "last", samples: int = 20,
                      seed: int = 0) -> ScenarioForecast:
    """Read ``path``, cut its prediction windows, forecast them (the objects behind the JSON and plot)."""
    path = Path(path)
    scenario, tables = read_scenario(path)
    items = observed_windows(tables, scenario, predictor.windows, anchor, source=path)
    return ScenarioForecast(scenario=path.name, predictor=predictor,
                            anchors=forecast_windows(predictor, items, samples, seed))


def predict_scenario(path: str | Path, run: str | Path | Predictor | None = None, anchor: str | int = "last",
                     samples: int = 20, *, checkpoint: str | Path | None = None, seed: int = 0) -> dict[str, Any]:
    """Forecasts for one scenario folder as the JSON structure of the module docstring.

    ``run``: a run folder, an already loaded :class:`Predictor`, or None for ``checkpoint`` / the
    bundled model.
    """
    predictor = run if isinstance(run, Predictor) else load_predictor(run, checkpoint)
    return forecast_scenario(path, predictor, anchor, samples, seed).to_json()


# ------------------------------------------------------------------------------------ bundles
def _scalar_metrics(metrics: dict[str, Any], prefix: str) -> dict[str, float | None]:
    return {k: v for k, v in sorted(metrics.items())
            if k.startswith(prefix) and (v is None or isinstance(v, (int, float))) and not isinstance(v, bool)}


def _bundle_readme(card: dict[str, Any]) -> str:
    """A short human-readable card (card.json holds everything)."""
    groups = schema.CATEGORIES + ("all",)
    header = "| metric (test) | " + " | ".join(groups) + " |\n|---|" + "---:|" * len(groups) + "\n"
    rows = ""
    for n, name in README_METRICS:
        cells = [card["test_metrics"].get(metric_key("test", n, name, g)) for g in groups]
        rows += f"| {setting(n)}/{name} | " + " | ".join("–" if c is None else f"{c:.3f}" for c in cells) + " |\n"
    counts = ", ".join(f"{g} {int(card['test_metrics'].get(metric_key('test', 1, 'count', g)) or 0)}" for g in groups)
    return (f"# Bundled model `{card['name']}`\n\nWritten by `python -m loki_exp.predict bundle` from run "
            f"`{card['source_run']}` ({card['checkpoint']}, epoch {card['epoch']}); do not edit by hand.\n\n"
            f"Trained with:\n\n```\n{card['training_command']}\n```\n\n{card['parameters']:,} parameters, "
            f"{card['weights_bytes'] / 2**20:.1f} MB of weights. Test metrics of that run (m; targets: {counts}):\n\n"
            f"{header}{rows}")


def bundle(run_dir: str | Path, out: str | Path | None = None, which: str = "best",
           max_bytes: int = MAX_BUNDLE_BYTES) -> Path:
    """Write a bundle of ``run_dir`` into ``out`` (default: the package's ``pretrained/<name>``):
    weights only, the run's prediction config, its card (command, test metrics) and README."""
    run_dir = Path(run_dir)
    config, checkpoint = _run_parts(run_dir, which)
    predictor = build_predictor(config, read_weights(checkpoint), str(checkpoint))
    out = Path(out) if out is not None else BUNDLE_ROOT / config["name"]
    metrics_file = run_dir / "metrics.json"
    metrics = json.loads(metrics_file.read_text()) if metrics_file.is_file() else {}
    if not _scalar_metrics(metrics, "test/"):
        raise PredictError(f"{metrics_file}: no test metrics; bundle a run that finished its test")
    overrides_file = run_dir / ".hydra" / "overrides.yaml"
    overrides = yaml.safe_load(overrides_file.read_text()) if overrides_file.is_file() else metrics.get("overrides", [])
    ckpt = torch.load(checkpoint, map_location="cpu", weights_only=True)
    state = {k: v.detach().clone().contiguous() for k, v in predictor.model.state_dict().items()}
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=out.parent))
    tmp.chmod(0o755)  # mkdtemp's 0700 would travel into the package
    try:
        torch.save(state, tmp / WEIGHTS_FILE)
        size = (tmp / WEIGHTS_FILE).stat().st_size
        if size > max_bytes:
            raise PredictError(f"weights of {run_dir} are {size / 2**20:.1f} MB; a bundle may hold at most "
                               f"{max_bytes / 2**20:.1f} MB")
        (tmp / CONFIG_FILE).write_text(yaml.safe_dump(config, sort_keys=False))
        card = {
            "name": config["name"], "experiment": metrics.get("experiment"), "data": metrics.get("data"),
            "model": config["model"].get("_target_"), "seed": config["seed"],
            "training_command": " ".join(["python -m loki_exp", *overrides]),
            "source_run": str(run_dir.resolve()),
            "checkpoint": str(checkpoint.relative_to(run_dir) if checkpoint.is_relative_to(run_dir) else checkpoint),
            "epoch": ckpt.get("epoch"), "global_step": ckpt.get("global_step"),
            "parameters": sum(v.numel() for v in predictor.model.parameters()),
            "weights_bytes": size, "weights_sha256": hashlib.sha256((tmp / WEIGHTS_FILE).read_bytes()).hexdigest(),
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "best_validation": _scalar_metrics(metrics, "best/"),
            "test_metrics": _scalar_metrics(metrics, "test/"),
        }
        (tmp / CARD_FILE).write_text(json.dumps(card, indent=1, allow_nan=False) + "\n")
        (tmp / README_FILE).write_text(_bundle_readme(card))
        load_bundle(tmp)  # what was written loads back
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return out


# --------------------------------------------------------------------------------------- CLI
def _predict_main(argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m loki_exp.predict",
        description="Forecasts for one raw LOKI-format scenario folder (world coordinates of load_tracks). "
                    "`python -m loki_exp.predict bundle RUN_DIR` rebuilds the bundled model.")
    parser.add_argument("scenario_dir", type=Path, help="one scenario folder (label3d_*, label2d_*, odom_* files)")
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--run", type=Path, help="a finished run folder (its best checkpoint)")
    source.add_argument("--checkpoint", type=Path, help="a Lightning checkpoint in RUN_DIR/checkpoints/, or a bundle folder")
    parser.add_argument("--anchor", default="last", help="the last observed frame: a frame number, last (default) or all")
    parser.add_argument("--samples", type=int, default=20, help="N sampled futures per agent (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sampled futures (default 0)")
    parser.add_argument("--out", type=Path, help="write the JSON here (default: print it)")
    parser.add_argument("--plot", type=Path, help="bird's-eye-view PNG of one anchor (the last predicted)")
    parser.add_argument("--plot-anchor", type=int, default=None, help="the anchor frame --plot draws")
    args = parser.parse_args(argv)
    predictor = load_predictor(args.run, args.checkpoint)
    result = forecast_scenario(args.scenario_dir, predictor, args.anchor, args.samples, args.seed)
    text = json.dumps(result.to_json())
    if args.out is None:
        print(text)
    else:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
        log.info("%d anchors, %d agent forecasts -> %s", len(result.anchors),
                 sum(a.window.sample.num_agents for a in result.anchors), args.out)
    if args.plot is not None:
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        result.plot(args.plot_anchor).savefig(args.plot)
        log.info("bird's-eye view -> %s", args.plot)
    return 0


def _bundle_main(argv: Sequence[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m loki_exp.predict bundle",
                                     description="Bundle a finished run's model (weights only, config, card).")
    parser.add_argument("run_dir", type=Path, help="a finished run folder (it holds .hydra/, checkpoints/, metrics.json)")
    parser.add_argument("--ckpt", default="best", help="best (default), last, or a checkpoint path")
    parser.add_argument("--out", type=Path, default=None,
                        help="bundle folder (default: the package's pretrained/<experiment_name>)")
    args = parser.parse_args(argv)
    print(bundle(args.run_dir, args.out, args.ckpt))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Exit code 0, or 2 with one ``error:`` line for input that cannot be used."""
    argv = list(sys.argv[1:] if argv is None else argv)
    logging.basicConfig(level=logging.WARNING, format="[%(levelname)s] %(name)s: %(message)s")
    log.setLevel(logging.INFO)
    try:
        return _bundle_main(argv[1:]) if argv[:1] == ["bundle"] else _predict_main(argv)
    except (PredictError, DataFormatError, FileNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
