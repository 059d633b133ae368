"""Lightning callbacks doing the cross-cutting work of every run (the design card's callbacks).

They read what :class:`~loki_exp.system.ForecastSystem` computed (``system.results[stage]``, flat
metric keys including confusion matrices) and write it out: ``metrics.json``, bird's-eye-view plots
in TensorBoard, and the end-of-run summary table. All of them act on the global-zero process only.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import lightning as L
import matplotlib.pyplot as plt
import torch
from lightning.fabric.utilities.seed import seed_everything
from lightning.pytorch.callbacks import Callback
from lightning.pytorch.loggers import TensorBoardLogger
from lightning.pytorch.trainer.states import TrainerFn
from rich.console import Console
from rich.table import Table

from loki_exp.data.batch import SceneBatch
from loki_exp.metric_keys import best_of_names, metric_key, sample_settings
from loki_exp.metrics import GROUPS
from loki_exp.run_record import RunClock, machine, update_metrics_file, write_run_record
from loki_exp.viz import plot_scene

log = logging.getLogger(__name__)


class MetricsJsonWriter(Callback):
    """Writes ``metrics.json`` (the record of :func:`~loki_exp.run_record.metrics_record`) after the
    fit (or the validation of a model with nothing to fit) and again after the test, so a run with
    ``test=false`` has one too.

    ``val/...`` keys come from the last validation epoch of the fit, ``test/...`` from the test of
    the best checkpoint; counts are the ``<stage>/N<k>/count/<group>`` keys (scored targets per
    category) and ``<stage>/N<k>/intent_count/<type>`` (scored frames). ``identity`` is set by
    :func:`loki_exp.pipeline.build_run` from the run's config. The run's cost (``cost/...``, see
    :class:`~loki_exp.run_record.RunClock`) is counted from this callback's creation, i.e. from the
    start of the run's setup.
    """

    def __init__(self, path: str) -> None:
        self.path = Path(path)
        self.identity: dict[str, Any] = {}
        self.clock = RunClock()

    def write(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        """The record of :func:`~loki_exp.run_record.metrics_record`, merged into the file."""
        if trainer.is_global_zero:
            write_run_record(self.path, self.identity, pl_module.results, trainer,
                             {**self.clock.record(), "machine": machine()})
            log.info("wrote %s", self.path)

    def on_fit_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self.write(trainer, pl_module)

    def on_validation_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if trainer.state.fn == TrainerFn.VALIDATING:  # trainer.validate: no fit follows (model=cv)
            self.write(trainer, pl_module)

    def on_test_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self.write(trainer, pl_module)

    def record_cost(self) -> None:
        """The run's wall, CPU and peak memory again, measured in the launching process once every
        stage has returned. Why: a spawning strategy (``trainer=ddp_cpu``) writes the record in its
        rank-0 worker, whose own usage is one process of one stage (the main job's ``cost/cpu_s``
        read 44.1 s for 771 s of two busy processes); here the workers are joined, so their usage
        counts (``cost/threads`` stays the workers')."""
        if self.path.is_file():
            cost = self.clock.record()
            cost.pop("cost/threads")
            update_metrics_file(self.path, cost)


def summary_table(results: dict[str, Any], stage: str = "test") -> Table:
    """The paper's Table 2 and 3 layout for one run: a row per category, (min)ADE/FDE per N."""
    settings = sample_settings(results, stage)
    table = Table(title=f"{stage} metrics (m; intention accuracy in %)")
    table.add_column("category")
    columns = []  # (n, metric name) per column
    for n in settings:
        for name in best_of_names(n):
            columns.append((n, name))
            table.add_column(f"{name} N{n}", justify="right")
    table.add_column("targets", justify="right")
    first = settings[0] if settings else 1
    fmt = lambda v: "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.3f}"
    for group in GROUPS:
        count = results.get(metric_key(stage, first, "count", group))
        table.add_row(group, *(fmt(results.get(metric_key(stage, n, name, group))) for n, name in columns),
                      "-" if count is None else str(int(count)))
    for agent_type in ("vehicle", "pedestrian"):
        accs = [results.get(metric_key(stage, n, "intent_acc", agent_type)) for n in settings]
        if any(a is not None for a in accs):
            cells = ["-" if a is None or not math.isfinite(a) else f"{100 * a:.1f}" for a in accs]
            table.add_row(f"intent acc {agent_type}", *sum(([c, ""] for c in cells), []), "")
    return table


class SummaryTable(Callback):
    """Prints :func:`summary_table` of the test at the end of the run."""

    def on_test_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        results = getattr(pl_module, "results", {}).get("test")
        if trainer.is_global_zero and results:
            Console().print(summary_table(results))


class EpochSeed(Callback):
    """Reseeds every RNG at the start of each training epoch from (seed, epoch), and at the start of
    each validation and each test from the seed.

    Lightning restores weights, optimiser and loop state from a checkpoint but not the random
    generators; with this reseed an epoch's noise (dropout, latent samples) depends only on the seed
    and the epoch number (not on how many samples validation drew before), so a run resumed from
    an epoch-end checkpoint trains exactly like an uninterrupted one (the data order is seeded the
    same way by the data module's sampler). The validation and test reseeds make a pass's N = 20
    numbers a function of the weights alone: not of what drew random numbers before it (the
    TensorBoard BEV plots draw samples, the CSV logger does not: before this reseed the same run's
    validation minADE differed by logger, 1.876 against 1.867 m), every validation of a run scores
    its checkpoints on the same draws, and ``loki_exp.evaluate`` of a finished run reproduces them.
    """

    def __init__(self, seed: int) -> None:
        self.seed = int(seed)

    def on_train_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        seed_everything(self.seed * 1000 + trainer.current_epoch, workers=True, verbose=False)

    def on_validation_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        seed_everything(self.seed, workers=True, verbose=False)

    def on_test_epoch_start(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        seed_everything(self.seed, workers=True, verbose=False)


class BEVPlotLogger(Callback):
    """Logs bird's-eye-view plots (past, ground truth, N samples) of the first validation scenes to
    TensorBoard every ``every_n_epochs`` epochs; a no-op without a TensorBoard logger. Its samples
    leave the validation's random stream as it was (before 2026-12-22 they shifted the N = 20 draws
    of every batch after the first: a run's validation minADE differed from ``evaluate``'s)."""

    def __init__(self, num_scenes: int = 4, num_samples: int = 20, every_n_epochs: int = 1) -> None:
        self.num_scenes = num_scenes
        self.num_samples = num_samples
        self.every_n_epochs = every_n_epochs

    def _tensorboard(self, trainer: L.Trainer) -> TensorBoardLogger | None:
        return next((lg for lg in trainer.loggers if isinstance(lg, TensorBoardLogger)), None)

    def on_validation_batch_end(self, trainer: L.Trainer, pl_module: L.LightningModule, outputs: Any,
                                batch: SceneBatch, batch_idx: int, dataloader_idx: int = 0) -> None:
        if (batch_idx != 0 or trainer.sanity_checking or not trainer.is_global_zero
                or trainer.current_epoch % self.every_n_epochs):
            return
        logger = self._tensorboard(trainer)
        if logger is None:
            return
        # In a forked generator: the later batches' samples (the N = 20 numbers) stay those of a
        # validation without plots, as loki_exp.evaluate (no loggers) scores it.
        with torch.no_grad(), torch.random.fork_rng(devices=[] if pl_module.device.type == "cpu" else None):
            forecast = pl_module.model.predict(batch, self.num_samples)
        for scene in range(min(self.num_scenes, batch.num_scenes)):
            fig = plot_scene(batch, forecast, scene, title=f"epoch {trainer.current_epoch}, scene {scene}")
            logger.experiment.add_figure(f"val/bev/scene_{scene}", fig, global_step=trainer.global_step)
            plt.close(fig)
