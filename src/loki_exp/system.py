"""ForecastSystem: the one LightningModule that trains and scores every model.

The model only knows the :class:`~loki_exp.models.base.ForecastModel` interface (``loss``,
``predict``, data statistics, optimiser groups, optional manual step); everything generic lives
here: optimisers and schedulers from config, logging of every loss term, and, at validation and
test, ``predict`` with each N of ``num_samples`` feeding :mod:`loki_exp.metrics` (N = 1 is the
model's most likely forecast, z = 0 for the LOKI model; at N > 1 intentions are scored on the sample
the ground-truth trajectory selected). The computed results of the last evaluation epoch are kept in
:attr:`ForecastSystem.results` (including the confusion matrices, which are not scalars) for the
callbacks that write ``metrics.json``, tables and plots.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence

import lightning as L
import torch
from torch import Tensor
from torch.optim import Optimizer

from loki_exp.data.batch import Forecast, SceneBatch
from loki_exp.data.datamodule import SceneDataModule
from loki_exp.metric_keys import PROTOCOLS, best_of_names, check_protocols, metric_key, qualify
from loki_exp.metrics import ForecastMetrics
from loki_exp.models.base import ForecastModel


OptimizerFactory = Callable[..., Optimizer]
SchedulerFactory = Callable[[Optimizer], Any]
EVAL_STAGES = ("val", "test")


class ForecastSystem(L.LightningModule):
    """Train any :class:`ForecastModel`; evaluate it at every N of ``num_samples``.

    :param optimizer: a partial optimiser (Hydra ``_partial_: true``), called once per entry of
        ``model.optimizer_groups()``; default Adam(lr=1e-4), the paper's setting.
    :param scheduler: an optional partial LR scheduler taking an optimiser.
    :param scheduler_monitor: the metric a plateau scheduler watches.
    :param num_samples: the N of each evaluation setting (paper: 1 and 20).
    :param protocol: the primary best-of-N protocol (plain ``minADE`` keys); it and the
        ``extra_protocols`` (default: all) are logged as ``minADE_<protocol>`` too.
    :param horizon: future steps; read from the data module at setup when not given.
    """

    def __init__(
        self,
        model: ForecastModel,
        optimizer: OptimizerFactory | None = None,
        scheduler: SchedulerFactory | None = None,
        scheduler_monitor: str = "val/N20/minADE/all",
        num_samples: Sequence[int] = (1, 20),
        protocol: str = "per_agent",
        extra_protocols: Sequence[str] = PROTOCOLS,
        horizon: int | None = None,
    ) -> None:
        super().__init__()
        check_protocols([protocol], "system.protocol")
        check_protocols(extra_protocols, "system.extra_protocols")
        if not num_samples or any(int(n) < 1 for n in num_samples):
            raise ValueError(f"system.num_samples={list(num_samples)}; expected positive sample counts")
        self.model = model
        self.optimizer_factory = optimizer or (lambda params: torch.optim.Adam(params, lr=1e-4))
        self.scheduler_factory = scheduler
        self.scheduler_monitor = scheduler_monitor
        self.num_samples = tuple(int(n) for n in num_samples)
        self.protocol = protocol
        self.extra_protocols = tuple(extra_protocols)
        self.automatic_optimization = not model.manual_optimization
        self.metrics: torch.nn.ModuleDict | None = None
        self.results: dict[str, dict[str, Any]] = {}
        if horizon is not None:
            self._build_metrics(horizon)

    # ------------------------------------------------------------------------------ setup
    def _build_metrics(self, horizon: int) -> None:
        self.metrics = torch.nn.ModuleDict({
            f"{stage}_N{n}": ForecastMetrics(n, horizon, self.protocol, self.extra_protocols)
            for stage in EVAL_STAGES
            for n in self.num_samples
        })

    def setup(self, stage: str) -> None:
        """Fit the model's data statistics once per fit; build the metrics for the data's horizon.

        Runs before a checkpoint is restored, so a resumed run keeps the checkpoint's statistics.
        """
        datamodule = self.trainer.datamodule if self._trainer is not None else None
        if (self.metrics is None or stage == "fit") and not isinstance(datamodule, SceneDataModule):
            raise RuntimeError("ForecastSystem needs a SceneDataModule (trainer.fit(system, datamodule=...)) to "
                               "size its metrics (or horizon=) and to fit the model's data statistics")
        if self.metrics is None:
            self._build_metrics(datamodule.future_length())
        if stage == "fit":
            self.model.fit_data_statistics(datamodule.training_samples())

    def transfer_batch_to_device(self, batch: SceneBatch, device: torch.device, dataloader_idx: int) -> SceneBatch:
        return batch.to(device)

    # -------------------------------------------------------------------------- optimisers
    def configure_optimizers(self) -> Any:
        groups = self.model.optimizer_groups()
        if len(groups) > 1 and self.automatic_optimization:
            raise ValueError(
                f"{type(self.model).__name__} has optimizer groups {list(groups)}: several optimisers need "
                "manual_optimization = True and manual_training_step")
        optimizers = [self.optimizer_factory(params) for params in groups.values()]
        if self.scheduler_factory is None:
            return optimizers[0] if len(optimizers) == 1 else optimizers
        schedulers = [
            {"scheduler": self.scheduler_factory(opt), "interval": "epoch", "monitor": self.scheduler_monitor}
            for opt in optimizers
        ]
        return optimizers, schedulers

    # --------------------------------------------------------------------------- training
    def training_step(self, batch: SceneBatch, batch_idx: int) -> Tensor | None:
        if self.automatic_optimization:
            losses = self.model.loss(batch)
        else:
            opts = self.optimizers()
            opts = opts if isinstance(opts, list) else [opts]
            losses = self.model.manual_training_step(
                batch, dict(zip(self.model.optimizer_groups(), opts)), self.manual_backward)
        if "total" not in losses:
            raise KeyError(f"{type(self.model).__name__}.loss returned {sorted(losses)}; a 'total' entry is required")
        self._log_losses("train", losses, batch)
        return losses["total"] if self.automatic_optimization else None

    def on_train_epoch_end(self) -> None:
        if self.automatic_optimization or self.scheduler_factory is None:
            return
        schedulers = self.lr_schedulers()
        for scheduler in schedulers if isinstance(schedulers, list) else [schedulers]:
            scheduler.step()

    def _log_losses(self, stage: str, losses: dict[str, Tensor], batch: SceneBatch) -> None:
        on_step = stage == "train"
        for name, value in losses.items():
            self.log(f"{stage}/loss/{name}", value.detach(), on_step=on_step, on_epoch=True,
                     prog_bar=name == "total", batch_size=batch.num_scenes, sync_dist=not on_step)

    # ------------------------------------------------------------------------- evaluation
    def _evaluate(self, stage: str, batch: SceneBatch) -> None:
        self._log_losses(stage, self.model.loss(batch), batch)
        for n in self.num_samples:
            forecast: Forecast = self.model.predict(batch, n)
            self._check_forecast(forecast, batch, n)
            self.metrics[f"{stage}_N{n}"].update(forecast, batch)

    @staticmethod
    def _check_forecast(forecast: Forecast, batch: SceneBatch, n: int) -> None:
        """Shapes every metric relies on; sample probabilities must be a distribution over the K samples."""
        expected = (n, batch.num_agents, batch.t_fut, 2)
        if tuple(forecast.traj.shape) != expected:
            raise ValueError(f"predict returned traj of shape {tuple(forecast.traj.shape)}, expected {expected}")
        prob = forecast.sample_prob
        if prob is None:
            return
        if tuple(prob.shape) != expected[:2]:
            raise ValueError(f"predict returned sample_prob of shape {tuple(prob.shape)}, expected {expected[:2]}")
        total = prob.sum(0)
        if (prob < 0).any() or not torch.allclose(total, torch.ones_like(total), atol=1e-4):
            raise ValueError(
                "predict returned sample_prob that is not a distribution over the samples (min "
                f"{prob.min().item():.4g}, sums in [{total.min().item():.4g}, {total.max().item():.4g}])")

    def validation_step(self, batch: SceneBatch, batch_idx: int) -> None:
        self._evaluate("val", batch)

    def test_step(self, batch: SceneBatch, batch_idx: int) -> None:
        self._evaluate("test", batch)

    def _finish_epoch(self, stage: str) -> None:
        results: dict[str, Any] = {}
        for n in self.num_samples:
            metrics: ForecastMetrics = self.metrics[f"{stage}_N{n}"]
            for key, value in metrics.results().items():
                results[qualify(stage, n, key)] = value.tolist() if value.ndim else value.item()
            # fresh states must be normal tensors: validate()/test() run under inference mode, and
            # the no-grad validation of a later fit cannot update inference tensors in place
            with torch.inference_mode(False):
                metrics.reset()
        if self._trainer is not None and self.trainer.sanity_checking:
            return
        self.results[stage] = results
        scalars = {k: v for k, v in results.items() if isinstance(v, float) and math.isfinite(v)}
        # Values are already reduced across processes by torchmetrics; every rank logs the same.
        self.log_dict(scalars, prog_bar=False)
        n_max = max(self.num_samples)
        primary = metric_key(stage, n_max, best_of_names(n_max)[0], "all")
        if primary in scalars:
            self.log(f"{stage}_minADE", scalars[primary], prog_bar=True, logger=False)

    def on_validation_epoch_end(self) -> None:
        self._finish_epoch("val")

    def on_test_epoch_end(self) -> None:
        self._finish_epoch("test")
