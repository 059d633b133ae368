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

``--stage heldout`` scores the run on a fresh simulation of its benchmark preset (``--heldout-seed``,
default 1: other road networks and traffic than any the run trained or was validated on), 90 % of
whose scenarios form the test split (:func:`heldout_overrides`); the keys are written as ``test/...``
into ``evaluations/heldout_seed<S>[...].json``. Why: the ``small`` preset's validation split is 6
scenarios and its test split 13, too few to hold every action (its validation has no stopped
pedestrian); a held-out simulation is 58 scenarios that no setting was chosen on. The reference on
the same split: ``python -m loki_exp +experiment=cv data.source.seed=1 data.windows.test_fraction=0.9
data.windows.val_fraction=0.05`` (the overrides of :func:`heldout_overrides`).

``--stage heldout_traffic`` does the same on a traffic draw of the run's own simulation
(``data.source.traffic_seed``, ``--heldout-seed`` its seed): the networks the run trained on, with
traffic, egos and scenarios drawn anew. That is what the test split is to the training split (they
share the preset's networks), with 58 scenarios instead of 13, so it is the held-out split to read
before a test figure; ``--stage heldout`` asks how a setting carries over to roads never seen. The
reference: ``python -m loki_exp +experiment=cv data.source.traffic_seed=1
data.windows.test_fraction=0.9 data.windows.val_fraction=0.05``.

``--record`` is for a test-time setting adopted after a run finished (a new default that changes no
weight, such as the vehicles' persistence bias): the run's metrics.json is rewritten as the run would
have written it with the setting (validation from the last checkpoint, as the fit's last validation;
test from ``--ckpt``), and the overrides are kept in ``RUN_DIR/test_time_overrides.yaml``, which
:func:`load_run_config` applies from then on, so every tool that rebuilds the run (a plain
``evaluate``, ``results.paired``, ``predict``) scores what its metrics.json says. The checkpoint
stays the one the fit chose without the setting. Without ``--set`` it re-scores the run, with the
settings it already recorded, under the current code: for a metric whose definition changed (the
``joint`` protocol's groups, for one), so the run's metrics.json says what the code measures.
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
from loki_exp.data.batch import SceneSample
from loki_exp.cli import STAGES, add_set, run_command
from loki_exp.pipeline import Run, build_run, check_checkpoint, load_checkpoint
from loki_exp.run_record import metrics_record, update_metrics_file, write_run_record


def load_run_config(run_dir: Path, with_recorded: bool = True) -> DictConfig:
    """The run's composed config, with Hydra's runtime values pointing at ``run_dir`` (it may have
    moved) and, ``with_recorded``, the test-time overrides ``--record`` adopted for it."""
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
    return apply_overrides(cfg, recorded_overrides(run_dir) if with_recorded else [])


#: Test-time overrides that ``evaluate --record`` adopted for a run (a YAML list of KEY=VALUE).
RECORDED_OVERRIDES = "test_time_overrides.yaml"


def recorded_overrides(run_dir: Path) -> list[str]:
    """The overrides ``evaluate --record`` kept for ``run_dir`` (none: an empty list)."""
    path = run_dir / RECORDED_OVERRIDES
    if not path.is_file():
        return []
    items = OmegaConf.to_container(OmegaConf.load(path))
    if not isinstance(items, list) or not all(isinstance(item, str) for item in items):
        raise ValueError(f"{path}: expected a YAML list of KEY=VALUE strings, got {items!r}")
    return items


def combined_overrides(recorded: Sequence[str], new: Sequence[str]) -> list[str]:
    """``recorded`` with ``new`` on top, one entry per key; a key keeps the ``+`` it was first added
    with, since the recorded list is applied to the run's original config."""
    def key(item: str) -> str:
        return item.partition("=")[0].removeprefix("+")

    merged = {key(item): item for item in recorded}
    for item in new:
        previous = merged.get(key(item))
        added = previous is not None and previous.startswith("+")
        merged[key(item)] = "+" + item.removeprefix("+") if added else item
    return list(merged.values())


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


def load_trained(run_dir: Path, which: str, overrides: Sequence[str] = ()) -> Run:
    """The run rebuilt from its own config (with ``overrides``) with the checkpoint's weights, in eval mode."""
    cfg = load_run_config(run_dir)
    cfg = apply_overrides(cfg, overrides) if overrides else cfg
    checkpoint = find_checkpoint(run_dir, which)
    L.seed_everything(int(cfg.seed), workers=True)
    run = build_run(cfg, with_loggers=False)
    check_checkpoint(checkpoint, run.system, cfg, f"the run folder {run_dir}")  # a clear error for foreign weights
    payload = load_checkpoint(checkpoint)
    run.system.on_load_checkpoint(payload)
    run.system.load_state_dict(payload["state_dict"], strict=True)
    run.system.eval()
    return run


#: Stages scored on another simulation than the run's: the test split of it, under these overrides.
HELDOUT_STAGES = ("heldout", "heldout_traffic")
_MISSING = object()
#: A held-out simulation's split: 90 % of its scenarios are scored, the rest left unused.
HELDOUT_FRACTIONS = {"test_fraction": 0.9, "val_fraction": 0.05}


def load_split(run_dir: Path, which: str, stage: str, heldout_seed: int = 1,
               overrides: Sequence[str] = ()) -> tuple[Run, list[SceneSample]]:
    """The trained run (:func:`load_trained`, with the ``--set`` ``overrides``) and the windows of
    ``stage``, for the tools that score a checkpoint outside Lightning's loops: ``train`` / ``val`` /
    ``test`` as the run split them, ``heldout`` / ``heldout_traffic`` the test split of simulation /
    traffic draw ``heldout_seed`` (:func:`heldout_overrides`)."""
    if stage not in (*STAGES, "train"):
        raise ValueError(f"stage {stage!r}; expected one of {(*STAGES, 'train')}")
    held_out = stage in HELDOUT_STAGES
    split_overrides = heldout_overrides(load_run_config(run_dir), heldout_seed, stage) if held_out else []
    run = load_trained(run_dir, which, [*overrides, *split_overrides])
    split = "test" if held_out else stage
    run.datamodule.setup(split)
    return run, run.datamodule.samples[split]


def heldout_overrides(cfg: DictConfig, seed: int, stage: str = "heldout") -> list[str]:
    """Overrides that make the test split 90 % of the scenarios of simulation ``seed`` of the run's
    benchmark preset (``heldout``) or of traffic draw ``seed`` on the run's own simulation
    (``heldout_traffic``); an error for another data source or a seed the run trained on."""
    source = cfg.data.source
    target = str(source.get("_target_", ""))
    if not target.endswith(".SynthSource"):
        raise ValueError(f"--stage {stage} scores another simulation of the embedded benchmark (data=synth); "
                         f"this run's data source is {target!r}")
    if stage == "heldout":
        trained = [int(source.seed), *(int(s) for s in source.get("extra_train_seeds") or [])]
        if seed in trained:
            raise ValueError(f"--heldout-seed {seed}: the run trained on simulation seeds {trained}; give another seed")
        overrides = [f"data.source.seed={seed}"]
    elif stage == "heldout_traffic":
        trained = [int(s) for s in [source.get("traffic_seed"), *(source.get("extra_train_traffic_seeds") or [])]
                   if s is not None]
        if seed in trained:
            raise ValueError(f"--heldout-seed {seed}: the run trained on traffic draws {trained}; give another seed")
        overrides = [f"{'' if 'traffic_seed' in source else '+'}data.source.traffic_seed={seed}"]
    else:
        raise ValueError(f"stage {stage!r}; expected one of {HELDOUT_STAGES}")
    overrides += [f"data.windows.{k}={v}" for k, v in HELDOUT_FRACTIONS.items()]
    return overrides + [f"data.source.{extra}=[]" for extra in ("extra_train_seeds", "extra_train_traffic_seeds")
                        if extra in source]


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


def rebuild(run_dir: Path, overrides: Sequence[str], on_recorded: bool = True) -> tuple[Run, DictConfig]:
    """The run rebuilt with ``overrides`` on top of its recorded ones (``on_recorded=False``: of its
    config as it ran), seeded as the run was, and the config it was built from."""
    cfg = apply_overrides(load_run_config(run_dir, with_recorded=on_recorded), overrides)
    # As the run was set up, but as one job alone (the run's launcher may have run it side by side).
    runtime.configure(cfg.get("threads"), cfg.get("allocator_cache_mb"))
    L.seed_everything(int(cfg.seed), workers=True)
    return build_run(cfg, with_loggers=False, with_metrics_writer=False), cfg


def score(run: Run, cfg: DictConfig, run_dir: Path, which: str, stage: str) -> Path:
    """Score ``run_dir``'s ``which`` checkpoint on ``stage`` with the rebuilt ``run``; the results are
    in ``run.system.results[stage]``; returns the checkpoint's path."""
    checkpoint = find_checkpoint(run_dir, which)
    check_checkpoint(checkpoint, run.system, cfg, f"the config of {run_dir}")  # before any data is scored
    # Both stages reseed themselves (EpochSeed), as in the run; the summary table prints at a test's end.
    if stage == "test":
        run.trainer.test(run.system, datamodule=run.datamodule, ckpt_path=str(checkpoint), verbose=False,
                         weights_only=True)
    else:
        run.trainer.validate(run.system, datamodule=run.datamodule, ckpt_path=str(checkpoint), verbose=False,
                             weights_only=True)
        Console().print(summary_table(run.system.results["val"], stage="val"))
    return checkpoint


def evaluate(run_dir: Path, which: str = "best", out: Path | None = None, stage: str = "test",
             overrides: Sequence[str] = (), heldout_seed: int = 1) -> dict:
    """Score ``run_dir``'s checkpoint on ``stage`` with ``overrides``; returns the payload written to
    ``out`` (default: :func:`default_output`). ``heldout`` / ``heldout_traffic`` are the test stage of
    simulation / traffic draw ``heldout_seed`` (:func:`heldout_overrides`)."""
    if stage not in STAGES:  # before anything is built
        raise ValueError(f"stage {stage!r}; expected one of {STAGES}")
    scored, evaluation = stage, {"evaluated_stage": stage, "evaluation_overrides": list(overrides)}
    default = default_output(run_dir, stage, overrides)
    if stage in HELDOUT_STAGES:
        overrides = [*heldout_overrides(load_run_config(run_dir), heldout_seed, stage), *overrides]
        scored, evaluation["heldout_seed"] = "test", heldout_seed
        default = default.with_name(f"{stage}_seed{heldout_seed}{default.name.removeprefix(stage)}")
    run, cfg = rebuild(run_dir, overrides)
    checkpoint = score(run, cfg, run_dir, which, scored)
    evaluation["evaluated_checkpoint"] = str(checkpoint)
    return write_run_record(out or default, run.identity, run.system.results, run.trainer, evaluation)


def record(run_dir: Path, which: str, overrides: Sequence[str]) -> dict:
    """Rewrite ``run_dir``'s metrics.json at ``overrides`` (validation from the last checkpoint, test
    from ``which``) and keep them in :data:`RECORDED_OVERRIDES`; returns the new metrics.json."""
    kept = combined_overrides(recorded_overrides(run_dir), overrides)
    run, cfg = rebuild(run_dir, kept, on_recorded=False)  # one rebuild (data, model) for both stages
    last = score(run, cfg, run_dir, "last", "val")
    checkpoint = score(run, cfg, run_dir, which, "test")
    evaluation = {"recorded_test_time_overrides": kept, "recorded_checkpoints": {"val": str(last),
                                                                                 "test": str(checkpoint)}}
    # Scored first, then one atomic merge, then the overrides: a crash while scoring leaves the run as
    # it was, and between the two writes the same command completes it. The checkpoint keys stay the
    # fit's (no checkpoint info: a copied run's would name the original's).
    results = {stage: run.system.results[stage] for stage in ("val", "test")}
    payload = update_metrics_file(run_dir / "metrics.json", metrics_record(run.identity, results, None, evaluation))
    if kept:
        (run_dir / RECORDED_OVERRIDES).write_text(OmegaConf.to_yaml(OmegaConf.create(kept)))
    return payload


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m loki_exp.evaluate", description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path, help="a run's output folder (it holds .hydra/ and checkpoints/)")
    parser.add_argument("--ckpt", default="best", help="best (default), last, or a checkpoint path")
    parser.add_argument("--stage", choices=STAGES, default="test",
                        help="split to score (default: test; heldout: a fresh simulation of the benchmark; "
                             "heldout_traffic: fresh traffic on the run's own networks)")
    parser.add_argument("--heldout-seed", type=int, default=1,
                        help="simulation (heldout) or traffic-draw (heldout_traffic) seed (default 1)")
    add_set(parser)
    parser.add_argument("--out", type=Path, default=None,
                        help="metrics file (default: RUN_DIR/metrics.json for a plain test, else RUN_DIR/evaluations/)")
    parser.add_argument("--record", action="store_true",
                        help="adopt the --set values for the run: rewrite its metrics.json (val and test) and "
                             f"keep them in RUN_DIR/{RECORDED_OVERRIDES}; without --set, re-score it as it is")
    args = parser.parse_args(argv)
    if args.record:
        if args.out is not None or args.stage != "test":
            parser.error("--record writes both stages into RUN_DIR/metrics.json: drop --out and --stage")
        return run_command(lambda: record(args.run_dir, args.ckpt, args.overrides))
    return run_command(lambda: evaluate(args.run_dir, args.ckpt, args.out, args.stage, args.overrides,
                                        args.heldout_seed))


if __name__ == "__main__":
    sys.exit(main())
