"""``hydra/sweeper=resumable``: Hydra's basic grid sweeper that resumes, records and reports.

Hydra only accepts sweepers defined under the ``hydra_plugins`` package, hence this module; the
bookkeeping lives in :mod:`loki_exp.sweep`. Compared with the basic sweeper:

* ``resume=true`` (``hydra.sweeper.resume=true``, with ``hydra.sweep.dir`` naming the folder of the
  interrupted sweep) skips every job whose metrics.json is complete; the others are launched, through
  whichever launcher is configured (basic, joblib, submitit);
* every job runs even when some fail; the sweep then raises :class:`~loki_exp.sweep.SweepFailed`
  naming each failed job (Hydra exits non-zero), after writing the grid and outcomes to sweep.json;
* ``record_only=true`` writes the grid and each job's state on disk to sweep.json and launches
  nothing: for a grid whose jobs ran as several sweeps (on two cores, or in two sessions) and were
  copied into one folder, so that the tables read the whole grid with the jobs still to run marked
  missing.

The flag is a sweeper setting, not a task override such as ``+resume=true``: a task override would
enter every job's ``override_dirname`` and so move the job folders that resuming has to find.
"""


import logging
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

from hydra._internal.core_plugins import basic_sweeper
from hydra.core.config_store import ConfigStore
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.utils import JobReturn, JobStatus
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf, open_dict

from loki_exp import sweep as bookkeeping

log = logging.getLogger(__name__)


@dataclass
class ResumableSweeperConf:
    _target_: str = "hydra_plugins.loki_exp_sweeper.resumable_sweeper.ResumableSweeper"
    max_batch_size: Optional[int] = None
    params: Optional[Dict[str, str]] = None
    resume: bool = False
    record_only: bool = False


ConfigStore.instance().store(group="hydra/sweeper", name="resumable", node=ResumableSweeperConf, provider="loki_exp")


class ResumableSweeper(basic_sweeper.BasicSweeper):
    """The basic sweeper's grid, minus the finished jobs when resuming; failures named at the end."""

    def __init__(self, max_batch_size: Optional[int], params: Optional[Dict[str, str]] = None,
                 resume: bool = False, record_only: bool = False) -> None:
        super().__init__(max_batch_size=max_batch_size, params=params)
        self.record_only = bool(record_only)
        self.resume = bool(resume) or self.record_only  # what is recorded is what a resume would skip

    def job_config(self, overrides: Sequence[str], index: int) -> DictConfig:
        """The job's composed config, numbered as the launcher numbers it."""
        assert self.hydra_context is not None and self.config is not None
        cfg = self.hydra_context.config_loader.load_sweep_config(self.config, list(overrides))
        with open_dict(cfg):
            cfg.hydra.job.id = index
            cfg.hydra.job.num = index
        return cfg

    @staticmethod
    def job_dir(cfg: DictConfig) -> str:
        """The job's folder relative to the sweep folder (what run_job joins to hydra.sweep.dir)."""
        return str(OmegaConf.select(cfg, "hydra.sweep.subdir"))

    @staticmethod
    def identity(cfg: DictConfig) -> Dict[str, Any]:
        """What the results tables need to place a job that left no metrics.json."""
        choices = OmegaConf.to_container(cfg.hydra.runtime.choices)
        assert isinstance(choices, dict)
        select = lambda key: OmegaConf.select(cfg, key, default=None, throw_on_resolution_failure=False)
        return {"experiment": choices.get("experiment") or select("experiment_name"), "model": choices.get("model"),
                "data": choices.get("data"), "seed": select("seed"), "protocol": select("system.protocol"),
                "split": select("data.split"), "oracle_intention_hz": select("model.oracle_intention_hz")}

    def records(self, batches: List[List[List[str]]]) -> List[bookkeeping.JobRecord]:
        """Every job of the grid with its folder, task overrides and identity (composes each config,
        which also catches a composition error before anything runs, as the basic sweeper does)."""
        records = []
        for index, overrides in enumerate(job for batch in batches for job in batch):
            cfg = self.job_config(overrides, index)
            subdir = self.job_dir(cfg)
            if self.resume and self.job_dir(self.job_config(overrides, index + 1_000_000)) != subdir:
                raise HydraException(
                    f"hydra.sweep.subdir={cfg.hydra.sweep.subdir!r} depends on the job number; resuming "
                    "renumbers jobs, so it needs folders named by the overrides (the default "
                    "${hydra.job.override_dirname})")
            records.append(bookkeeping.JobRecord(index=index, dir=subdir, overrides=list(cfg.hydra.overrides.task),
                                                 identity=self.identity(cfg)))
        dirs = [r.dir for r in records]
        clashes = sorted({d for d in dirs if dirs.count(d) > 1})
        if clashes:
            raise HydraException(f"several jobs of the sweep share a folder: {clashes}")
        return records

    def sweep(self, arguments: List[str]) -> Any:
        assert self.config is not None and self.launcher is not None and self.hydra_context is not None
        parser = OverridesParser.create(config_loader=self.hydra_context.config_loader)
        overrides = parser.parse_overrides(self._parse_config() + list(arguments))
        jobs = [job for batch in self.split_arguments(overrides, None) for job in batch]
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        OmegaConf.save(self.config, sweep_dir / "multirun.yaml")
        records = self.records([jobs])
        finished = [r for r in records if bookkeeping.metrics_complete(sweep_dir / r.dir)]
        if self.resume:
            for record in finished:
                record.status = bookkeeping.SKIPPED
                log.info("resume: skipping #%d %s (metrics.json complete)", record.index, record.dir)
        elif finished:
            log.warning("%d jobs in %s already have a complete metrics.json and are run again; add "
                        "hydra.sweeper.resume=true to skip them", len(finished), sweep_dir)
        todo = [r for r in records if r.status == bookkeeping.PENDING]
        extra = {"config_name": self.config.hydra.job.config_name, "sweep_dir": str(sweep_dir)}
        bookkeeping.write_status(sweep_dir, records, extra)
        if self.record_only:
            log.info("sweep %s: %d jobs recorded, %d complete, %d not (record_only: nothing launched)",
                     sweep_dir, len(records), len(records) - len(todo), len(todo))
            return []
        log.info("sweep %s: %d jobs, %d to run, %d skipped", sweep_dir, len(records), len(todo), len(records) - len(todo))
        size = self.max_batch_size if self.max_batch_size and self.max_batch_size > 0 else max(len(todo), 1)
        returns: List[Sequence[JobReturn]] = []
        for start in range(0, len(todo), size):
            batch = todo[start:start + size]
            results = self.launcher.launch([jobs[r.index] for r in batch], initial_job_idx=batch[0].index)
            for record, result in zip(batch, results):
                self.settle(sweep_dir, record, result)
            bookkeeping.write_status(sweep_dir, records, extra)
            returns.append(results)
        failed = [r for r in records if r.status == bookkeeping.FAILED]
        if failed:
            raise bookkeeping.SweepFailed(bookkeeping.failure_message(sweep_dir, failed, len(records)))
        return returns

    @staticmethod
    def settle(sweep_dir: Path, record: bookkeeping.JobRecord, result: JobReturn) -> None:
        """The job's outcome into its record; a failure's traceback into the log and <job>/error.txt."""
        complete, reason = bookkeeping.metrics_state(sweep_dir / record.dir / bookkeeping.METRICS_FILE)
        if result.status == JobStatus.COMPLETED and complete:
            record.status, record.error = bookkeeping.COMPLETE, None
            return
        error = result._return_value if result.status != JobStatus.COMPLETED else \
            f"the job returned but left no complete metrics.json ({reason})"
        record.status = bookkeeping.FAILED
        record.error = bookkeeping.describe_error(error) if isinstance(error, BaseException) else str(error)
        text = "".join(traceback.format_exception(error)) if isinstance(error, BaseException) else str(error)
        log.error("job #%d %s failed:\n%s", record.index, record.dir, text)
        job_dir = sweep_dir / record.dir
        if job_dir.is_dir():
            (job_dir / "error.txt").write_text(text)
