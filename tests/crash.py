"""A callback that kills its own process the hard way (SIGKILL), for the resume tests.

Added to a run with ``+callbacks.crash._target_=crash.KillMidEpoch +callbacks.crash.epoch=1``: the
process dies in the middle of that epoch, after the previous epoch's checkpoint was written, with
no chance to clean up (no ``finally``, no Lightning teardown), as a machine failure would.
"""

from __future__ import annotations

import os
import signal

import lightning as L
from lightning.pytorch.callbacks import Callback


class KillMidEpoch(Callback):
    """SIGKILL after ``batch + 1`` training batches of epoch ``epoch``."""

    def __init__(self, epoch: int = 1, batch: int = 1) -> None:
        self.epoch, self.batch = epoch, batch

    def on_train_batch_end(self, trainer: L.Trainer, pl_module: L.LightningModule, outputs, batch, batch_idx: int) -> None:
        if trainer.current_epoch == self.epoch and batch_idx >= self.batch:
            os.kill(os.getpid(), signal.SIGKILL)
