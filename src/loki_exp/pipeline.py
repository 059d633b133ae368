"""Building a run from its composed config, shared by ``python -m loki_exp`` and ``loki_exp.evaluate``.

Everything a run is made of (data module, model, system, callbacks, loggers, trainer) comes from
the config through ``hydra.utils.instantiate``; this module only wires the pieces together, so the
training entry point and the evaluation of a finished run cannot drift apart.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lightning as L
import torch
import yaml
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from lightning.pytorch.callbacks import Callback
from lightning.pytorch.loggers import Logger
from omegaconf import DictConfig, OmegaConf

from loki_exp import runtime
from loki_exp.callbacks import MetricsJsonWriter
from loki_exp.data.datamodule import SceneDataModule
from loki_exp.models.base import ForecastModel
from loki_exp.system import ForecastSystem

log = logging.getLogger(__name__)


@dataclass
class Run:
    """The instantiated pieces of one run."""

    datamodule: SceneDataModule
    system: ForecastSystem
    trainer: L.Trainer
    callbacks: list[Callback]
    identity: dict[str, Any]


def instantiate_group(group: DictConfig | None, kind: type) -> list[Any]:
    """Instantiate every ``_target_`` entry of a callbacks/logger group (an empty group gives [])."""
    if not group:
        return []
    objects = []
    for name, node in group.items():
        if not isinstance(node, DictConfig) or "_target_" not in node:
            raise ValueError(f"config entry {name!r} has no _target_; every entry must name a {kind.__name__}")
        obj = instantiate(node)
        if not isinstance(obj, kind):
            raise TypeError(f"config entry {name!r} built a {type(obj).__name__}, expected a {kind.__name__}")
        objects.append(obj)
    return objects


def run_identity(cfg: DictConfig) -> dict[str, Any]:
    """Who a run is, for metrics.json and the results tables: experiment, model, data, seed, overrides."""
    choices: dict[str, Any] = {}
    overrides: list[str] = []
    if HydraConfig.initialized():
        hydra_cfg = HydraConfig.get()
        choices = OmegaConf.to_container(hydra_cfg.runtime.choices)
        overrides = list(hydra_cfg.overrides.task)
    return {
        "experiment": choices.get("experiment") or cfg.get("experiment_name"),
        "experiment_name": cfg.get("experiment_name"),
        "model": choices.get("model"),
        "data": choices.get("data"),
        "seed": int(cfg.seed),
        "overrides": overrides,
        "protocol": cfg.system.protocol,
        "config": OmegaConf.to_container(cfg, resolve=True),
    }


#: Where a checkpoint records which model it holds (written by :class:`CheckpointIdentity`).
IDENTITY_KEY = "loki_exp"
EXPERIMENT_DIR = Path(__file__).resolve().parent / "conf" / "experiment"


class CheckpointIdentity(Callback):
    """Writes the model's class and config into every checkpoint, so that evaluating or resuming
    with a checkpoint of another model can say which model it holds (plain types: weights_only)."""

    def __init__(self, model_config: dict[str, Any], experiment: str | None) -> None:
        self.record = {"model": model_config.get("_target_"), "model_config": model_config, "experiment": experiment}

    def on_save_checkpoint(self, trainer: L.Trainer, pl_module: L.LightningModule, checkpoint: dict[str, Any]) -> None:
        checkpoint[IDENTITY_KEY] = self.record


def experiments_with_schedules() -> list[str]:
    """The experiments of conf/experiment/ that define ``schedules:`` (what ``schedule=`` selects from)."""
    return sorted(path.stem for path in EXPERIMENT_DIR.glob("*.yaml")
                  if "schedules" in (yaml.safe_load(path.read_text()) or {}))


def check_schedule(cfg: DictConfig) -> None:
    """``schedule=`` other than the default must select one of the experiment's ``schedules:``
    (on an experiment without them it would silently do nothing)."""
    schedule = cfg.get("schedule", "paper")
    schedules = cfg.get("schedules")
    name = cfg.get("experiment_name")
    if schedules is None and schedule != "paper":
        raise ValueError(f"schedule={schedule} but experiment {name!r} defines no schedules: (it would change "
                         f"nothing); experiments with schedules: {', '.join(experiments_with_schedules())}")
    if schedules is not None and schedule not in schedules:
        raise ValueError(f"schedule={schedule}; experiment {name!r} has schedules {sorted(schedules)}")


def build_system(cfg: DictConfig, model: ForecastModel) -> ForecastSystem:
    """The ForecastSystem of ``cfg.system`` around ``model`` (the optimiser from the optimizer group)."""
    system_cfg = cfg.system
    return ForecastSystem(
        model=model,
        optimizer=instantiate(system_cfg.optimizer),
        scheduler=instantiate(system_cfg.scheduler) if system_cfg.get("scheduler") else None,
        scheduler_monitor=system_cfg.scheduler_monitor,
        num_samples=list(system_cfg.num_samples),
        protocol=system_cfg.protocol,
        extra_protocols=list(system_cfg.get("extra_protocols", [])),
    )


def trainer_settings_for(model: ForecastModel, trainer_cfg: DictConfig) -> dict[str, Any]:
    """Trainer arguments the run decides: a model that steps itself (manual optimisation, e.g.
    S-GAN) clips inside its step, and Lightning rejects ``gradient_clip_val`` for it; and the last
    epoch always validates (the checkpoint choice must see the end of training): a run shorter than
    its recipe's validation period validates once, at its end; a longer one every gcd(epochs, period)."""
    settings: dict[str, Any] = {}
    if model.manual_optimization and trainer_cfg.get("gradient_clip_val"):
        log.warning("%s optimises itself (manual optimisation) and clips inside its own step: "
                    "trainer.gradient_clip_val=%s is not used", type(model).__name__, trainer_cfg.gradient_clip_val)
        settings["gradient_clip_val"] = None
    every, epochs = trainer_cfg.get("check_val_every_n_epoch"), trainer_cfg.get("max_epochs")
    if every and epochs and epochs > 0 and epochs % every:
        settings["check_val_every_n_epoch"] = epochs if epochs < every else math.gcd(epochs, every)
        log.info("validating every %d epochs instead of %d, so that the last of %d epochs validates",
                 settings["check_val_every_n_epoch"], every, epochs)
    return settings


def build_run(cfg: DictConfig, with_loggers: bool = True, with_metrics_writer: bool = True) -> Run:
    """Data module, model, system, callbacks, loggers and trainer of ``cfg`` (nothing is run).

    ``with_metrics_writer=False`` leaves out the config's :class:`MetricsJsonWriter`, for callers
    that write the record themselves (``loki_exp.evaluate`` writes to its own output file).
    """
    check_schedule(cfg)  # evaluate rebuilds runs through here too
    datamodule = instantiate(cfg.data, seed=int(cfg.seed))  # the run seed fixes the training order
    if not isinstance(datamodule, SceneDataModule):
        raise TypeError(f"data config built a {type(datamodule).__name__}; expected a SceneDataModule")
    model = instantiate(cfg.model)
    if not isinstance(model, ForecastModel):
        raise TypeError(f"model config built a {type(model).__name__}; expected a ForecastModel")
    system = build_system(cfg, model)
    identity = run_identity(cfg)
    callbacks = []
    for callback in instantiate_group(cfg.get("callbacks"), Callback):
        if isinstance(callback, MetricsJsonWriter):
            if not with_metrics_writer:
                continue
            callback.identity = identity
        callbacks.append(callback)
    model_config = OmegaConf.to_container(cfg.model, resolve=True)
    extra = [CheckpointIdentity(model_config, identity["experiment"])]
    loggers = instantiate_group(cfg.get("logger"), Logger) if with_loggers else []
    trainer = instantiate(cfg.trainer, callbacks=callbacks + extra, logger=loggers or False,
                          **trainer_settings_for(model, cfg.trainer))
    return Run(datamodule=datamodule, system=system, trainer=trainer, callbacks=callbacks, identity=identity)


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """A checkpoint's contents without unpickling arbitrary objects (``weights_only``)."""
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - unreadable, truncated, or holding non-weight objects
        raise ValueError(f"checkpoint {path} cannot be loaded as plain weights ({type(err).__name__}: "
                         f"{str(err).splitlines()[0] if str(err) else ''}); expected a loki_exp checkpoint") from None


def _short(target: str | None) -> str:
    return target.rsplit(".", 1)[-1] if target else "an unrecorded model"


def check_checkpoint(path: str | Path, system: ForecastSystem, cfg: DictConfig, where: str) -> None:
    """Fail clearly unless the checkpoint at ``path`` holds the model ``cfg`` builds (class, shapes).

    ``where`` names the config in the message ("the run's config", "the config of RUN_DIR").
    """
    checkpoint = load_checkpoint(path)
    record = checkpoint.get(IDENTITY_KEY) or {}
    built_target = cfg.model.get("_target_")
    built = f"{_short(built_target)} (experiment {cfg.get('experiment_name')!r})"
    held_target = record.get("model")
    held = f"{_short(held_target)} (experiment {record.get('experiment')!r})" if held_target else None
    if held_target and held_target != built_target:
        raise ValueError(f"checkpoint {path} holds a {held} model, but {where} builds a {built}; "
                         "expected a checkpoint of the same model")
    stored = checkpoint.get("state_dict")
    if not isinstance(stored, dict):
        raise ValueError(f"checkpoint {path} has no state_dict; expected a Lightning checkpoint of a loki_exp run")
    expected = system.state_dict()
    problems = [f"{k}: missing" for k in expected if k not in stored]
    problems += [f"{k}: not in the model" for k in stored if k not in expected]
    problems += [f"{k}: {list(stored[k].shape)} in the checkpoint, {list(v.shape)} built"
                 for k, v in expected.items() if k in stored and tuple(stored[k].shape) != tuple(v.shape)]
    if problems:
        differing = _config_differences(record.get("model_config") or {}, OmegaConf.to_container(cfg.model, resolve=True))
        raise ValueError(
            f"checkpoint {path} holds {'a ' + held if held else 'weights of another model'} whose weights do "
            f"not fit the {built} that {where} builds ({len(problems)} tensors differ, e.g. "
            f"{'; '.join(problems[:3])})" + (f"; model settings differ: {differing}" if differing else "")
            + "; expected a checkpoint of the same model and shape")


def _config_differences(held: dict[str, Any], built: dict[str, Any]) -> str:
    keys = [k for k in sorted(set(held) | set(built)) if held.get(k) != built.get(k)]
    return ", ".join(f"{k}={held.get(k)!r} in the checkpoint vs {built.get(k)!r}" for k in keys[:4])


def check_run_settings(cfg: DictConfig) -> None:
    """Settings that contradict each other fail before any data is generated or read."""
    if not cfg.get("train", True) and cfg.get("test", True) and cfg.get("ckpt_path") is None:
        raise ValueError("train=false needs ckpt_path= (the checkpoint to test); expected ckpt_path=PATH "
                         "or ckpt_path=last")


def resolve_checkpoint(ckpt_path: str | None, trainer: L.Trainer) -> Path | None:
    """The file ``ckpt_path`` names (``last``: the checkpoint callback's last.ckpt), None if none exists yet."""
    if ckpt_path is None:
        return None
    if ckpt_path == "last":
        dirpath = getattr(trainer.checkpoint_callback, "dirpath", None)
        path = Path(dirpath) / "last.ckpt" if dirpath else None
        return path if path is not None and path.is_file() else None
    return Path(ckpt_path)


def best_checkpoint(trainer: L.Trainer) -> str | None:
    """The best checkpoint the run saved, or None (no checkpoint callback, or no validation ran)."""
    callback = trainer.checkpoint_callback
    path = getattr(callback, "best_model_path", "") if callback is not None else ""
    return path if path and Path(path).is_file() else None


def train(cfg: DictConfig) -> float | None:
    """Seed, fit (resuming from ``cfg.ckpt_path``), test the best checkpoint; the best validation score.

    The returned value is ``cfg.optimized_metric`` of the best checkpoint (validation minADE, N = 20),
    what Hydra sweepers minimise.
    """
    check_run_settings(cfg)
    launcher = HydraConfig.get().launcher if HydraConfig.initialized() else None
    runtime.configure(cfg.get("threads"), cfg.get("allocator_cache_mb"), launcher)
    L.seed_everything(int(cfg.seed), workers=True)
    run = build_run(cfg)
    trainer = run.trainer
    resume = resolve_checkpoint(cfg.get("ckpt_path"), trainer)
    if resume is not None:  # another model's checkpoint fails here, naming both models
        check_checkpoint(resume, run.system, cfg, "the run's config")
    learns = any(p.requires_grad for p in run.system.model.parameters())
    if cfg.get("train", True) and not learns:
        # A reference with no parameters (the constant-velocity model): nothing to fit, so its
        # validation numbers come from one validation pass (they choose its settings, never test).
        log.info("%s has no trainable parameters: validating and testing without fitting",
                 type(run.system.model).__name__)
        trainer.validate(run.system, datamodule=run.datamodule, verbose=False)
    elif cfg.get("train", True):
        trainer.fit(run.system, datamodule=run.datamodule, ckpt_path=cfg.get("ckpt_path"), weights_only=True)
    elif cfg.get("ckpt_path") is None and cfg.get("test", True):
        raise ValueError("train=false needs ckpt_path= (the checkpoint to test)")
    if cfg.get("test", True):
        if cfg.get("train", True) and not learns:
            ckpt = None
        elif cfg.get("train", True):
            ckpt = best_checkpoint(trainer)
            if ckpt is None:
                log.warning("no best checkpoint was saved (validation disabled?): testing the final weights")
        else:
            ckpt = cfg.ckpt_path
        log.info("testing checkpoint %s", ckpt or "<final weights>")
        trainer.test(run.system, datamodule=run.datamodule, ckpt_path=ckpt, verbose=False, weights_only=True)
    for writer in run.callbacks:
        if isinstance(writer, MetricsJsonWriter):
            writer.record_cost()
    callback = trainer.checkpoint_callback
    score = getattr(callback, "best_model_score", None) if callback is not None else None
    if score is None:
        score = trainer.callback_metrics.get(cfg.optimized_metric)
    return None if score is None else float(score)
