"""``python -m loki_exp.evaluate RUN_DIR``: score a finished run again from its folder, no retraining.

The run's own composed config (``RUN_DIR/.hydra/config.yaml``, with ``hydra.yaml`` for the
``${hydra:...}`` values) rebuilds the data module, model and system exactly as trained; the best
checkpoint (or ``--ckpt last`` / a path) is tested, the summary table printed, and the test keys of
``RUN_DIR/metrics.json`` updated (or written to ``--out``). The test is seeded, so the numbers equal
those the run wrote at the end of its fit. A checkpoint of another model or shape fails before
anything is scored, naming the model it holds and the one the run's config builds; checkpoints are
loaded with ``weights_only`` (no arbitrary objects are unpickled).

``--set KEY=VALUE`` changes the config before the rebuild (test-time settings such as PECNet's
truncation ``model.sigma_sample`` or ``system.num_samples``; the weights still come from the
checkpoint), and ``--stage val`` scores the validation split instead, which is where such a setting
is chosen: never on test. Either writes ``RUN_DIR/evaluations/<stage>[_KEY=VALUE...].json`` unless
``--out`` is given, so the run's own metrics.json keeps what the run measured.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence

import lightning as L
from hydra.conf import HydraConf
from hydra.core.hydra_config import HydraConfig
from hydra.core.utils import setup_globals
from omegaconf import DictConfig, OmegaConf
from rich.console import Console

from loki_exp import runtime
from loki_exp.callbacks import summary_table
from loki_exp.cli import run_command
from loki_exp.pipeline import Run, build_run, check_checkpoint, load_checkpoint
from loki_exp.run_record import write_run_record


def load_run_config(run_dir: Path) -> DictConfig:
    """The run's composed config, with Hydra's runtime values pointing at ``run_dir`` (it may have moved)."""
    config_file, hydra_file = run_dir / ".hydra" / "config.yaml", run_dir / ".hydra" / "hydra.yaml"
    for required in (config_file, hydra_file):
        if not required.is_file():
            raise FileNotFoundError(f"{required} not found: {run_dir} is not the output folder of a loki_exp run")
    cfg = OmegaConf.load(config_file)
    hydra_cfg = OmegaConf.load(hydra_file)
    hydra_cfg.hydra.runtime.output_dir = str(run_dir.resolve())
    setup_globals()  # the ${hydra:...} and ${now:...} resolvers
    typed = OmegaConf.structured(HydraConf)  # set_config needs Hydra's schema node
    OmegaConf.set_struct(typed, False)  # hydra.yaml also holds plugin keys the schema lacks
    typed = OmegaConf.merge(typed, hydra_cfg.hydra)
    HydraConfig.instance().set_config(OmegaConf.create({"hydra": typed}))
    return cfg


def find_checkpoint(run_dir: Path, which: str) -> Path:
    """``best`` (from metrics.json, else the only checkpoints/best*.ckpt), ``last``, or a path."""
    if which == "last":
        path = run_dir / "checkpoints" / "last.ckpt"
    elif which == "best":
        metrics = run_dir / "metrics.json"
        recorded = json.loads(metrics.read_text()).get("best_checkpoint") if metrics.is_file() else None
        if recorded:
            path = run_dir / recorded
        else:
            candidates = sorted((run_dir / "checkpoints").glob("best*.ckpt"))
            if len(candidates) != 1:
                raise FileNotFoundError(
                    f"{run_dir}: no best_checkpoint in metrics.json and {len(candidates)} checkpoints/best*.ckpt "
                    "files; pass --ckpt PATH")
            path = candidates[0]
    else:
        path = Path(which)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {path} not found")
    return path


def load_trained(run_dir: Path, which: str) -> Run:
    """The run rebuilt from its own config with the checkpoint's weights, in eval mode."""
    cfg = load_run_config(run_dir)
    checkpoint = find_checkpoint(run_dir, which)
    L.seed_everything(int(cfg.seed), workers=True)
    run = build_run(cfg, with_loggers=False)
    check_checkpoint(checkpoint, run.system, cfg, f"the run folder {run_dir}")  # a clear error for foreign weights
    payload = load_checkpoint(checkpoint)
    run.system.on_load_checkpoint(payload)
    run.system.load_state_dict(payload["state_dict"], strict=True)
    run.system.eval()
    return run


STAGES = ("test", "val")
_MISSING = object()


def apply_overrides(cfg: DictConfig, overrides: Sequence[str]) -> DictConfig:
    """``KEY=VALUE`` dotlist overrides of keys the run's config already has (a typo is an error);
    ``+KEY=VALUE`` adds a key the run's config predates (a setting added to the model since)."""
    dotlist = []
    for item in overrides:
        key, sep, value = item.partition("=")
        adding = key.startswith("+")
        key = key.removeprefix("+")
        if not sep or not key:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE or +KEY=VALUE")
        present = OmegaConf.select(cfg, key, default=_MISSING) is not _MISSING
        if not adding and not present:
            raise ValueError(f"--set {item!r}: the run's config has no key {key!r} (+{key}=... adds it)")
        if adding and present:
            raise ValueError(f"--set {item!r}: the run's config has {key!r} already; drop the +")
        dotlist.append(f"{key}={value}")
    return OmegaConf.merge(cfg, OmegaConf.from_dotlist(dotlist))


def default_output(run_dir: Path, stage: str, overrides: Sequence[str]) -> Path:
    """metrics.json for a plain re-test; evaluations/<stage>[_overrides].json for anything else."""
    if stage == "test" and not overrides:
        return run_dir / "metrics.json"
    name = "_".join([stage, *(o.replace("/", "-") for o in overrides)])
    return run_dir / "evaluations" / f"{name}.json"


def evaluate(run_dir: Path, which: str = "best", out: Path | None = None, stage: str = "test",
             overrides: Sequence[str] = ()) -> dict:
    """Score ``run_dir``'s checkpoint on ``stage`` with ``overrides``; returns the payload written to
    ``out`` (default: :func:`default_output`)."""
    if stage not in STAGES:
        raise ValueError(f"stage {stage!r}; expected one of {STAGES}")
    cfg = apply_overrides(load_run_config(run_dir), overrides)
    checkpoint = find_checkpoint(run_dir, which)
    out = out or default_output(run_dir, stage, overrides)
    # As the run was set up, but as one job alone (the run's launcher may have run it side by side).
    runtime.configure(cfg.get("threads"), cfg.get("allocator_cache_mb"))
    L.seed_everything(int(cfg.seed), workers=True)
    run = build_run(cfg, with_loggers=False, with_metrics_writer=False)
    check_checkpoint(checkpoint, run.system, cfg, f"the config of {run_dir}")  # before any data is scored
    # Both stages reseed themselves (EpochSeed), as in the run; the summary table prints at a test's end.
    if stage == "test":
        run.trainer.test(run.system, datamodule=run.datamodule, ckpt_path=str(checkpoint), verbose=False,
                         weights_only=True)
    else:
        run.trainer.validate(run.system, datamodule=run.datamodule, ckpt_path=str(checkpoint), verbose=False,
                             weights_only=True)
        Console().print(summary_table(run.system.results["val"], stage="val"))
    evaluation = {"evaluated_checkpoint": str(checkpoint), "evaluated_stage": stage,
                  "evaluation_overrides": list(overrides)}
    return write_run_record(out, run.identity, run.system.results, run.trainer, evaluation)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m loki_exp.evaluate", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, help="a run's output folder (it holds .hydra/ and checkpoints/)")
    parser.add_argument("--ckpt", default="best", help="best (default), last, or a checkpoint path")
    parser.add_argument("--stage", choices=STAGES, default="test", help="split to score (default: test)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="change a config value before rebuilding (repeatable), e.g. model.sigma_sample=1.5")
    parser.add_argument("--out", type=Path, default=None,
                        help="metrics file (default: RUN_DIR/metrics.json for a plain test, else RUN_DIR/evaluations/)")
    args = parser.parse_args(argv)
    return run_command(lambda: evaluate(args.run_dir, args.ckpt, args.out, args.stage, args.overrides))


if __name__ == "__main__":
    sys.exit(main())
