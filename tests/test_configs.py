"""Configs say what runs: the optimiser follows system.lr in every experiment, `schedule=` fails
where it would change nothing, and every model config runs on its own."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from hydra.utils import instantiate

from loki_exp.pipeline import build_system, check_run_settings, check_schedule, experiments_with_schedules
from test_main import CONF, EXPERIMENTS, SEARCHPATH, composed, run_in_process

SGD_EXPERIMENTS = {"stgcnn_ethucy"}  # the official Social-STGCNN optimiser (synth: Adam, docs/baselines_synth.md)
MODELS = sorted(p.stem for p in (CONF / "model").glob("*.yaml"))


def built_optimizers(cfg) -> list[torch.optim.Optimizer]:
    """The optimisers the pipeline's ForecastSystem builds for ``cfg`` (no data, no trainer)."""
    system = build_system(cfg, instantiate(cfg.model))
    configured = system.configure_optimizers()
    optimizers = configured[0] if isinstance(configured, tuple) else configured
    return optimizers if isinstance(optimizers, list) else [optimizers]


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_experiment_builds_its_optimiser_with_the_lr_of_the_command_line(experiment: str) -> None:
    cfg = composed(f"+experiment={experiment}", "system.lr=0.123", "system.weight_decay=0.001")
    if not any(p.requires_grad for p in instantiate(cfg.model).parameters()):
        pytest.skip(f"{experiment}: a model without parameters has no optimiser")
    optimizers = built_optimizers(cfg)
    expected = torch.optim.SGD if experiment in SGD_EXPERIMENTS else torch.optim.Adam
    assert optimizers and all(type(opt) is expected for opt in optimizers), [type(o) for o in optimizers]
    for opt in optimizers:
        assert [group["lr"] for group in opt.param_groups] == [0.123] * len(opt.param_groups)
        assert all(group["weight_decay"] == 0.001 for group in opt.param_groups)


def test_experiment_lr_defaults_reach_the_optimiser() -> None:
    stgcnn = built_optimizers(composed("+experiment=stgcnn_ethucy"))
    assert type(stgcnn[0]) is torch.optim.SGD and stgcnn[0].param_groups[0]["lr"] == pytest.approx(0.01)
    assert stgcnn[0].param_groups[0]["momentum"] == 0.0  # train.sh: plain SGD
    stgcnn_synth = built_optimizers(composed("+experiment=stgcnn"))  # the synth recipe
    assert type(stgcnn_synth[0]) is torch.optim.Adam and stgcnn_synth[0].param_groups[0]["lr"] == pytest.approx(1e-3)
    sgan = built_optimizers(composed("+experiment=sgan"))
    assert len(sgan) == 2 and all(o.param_groups[0]["lr"] == pytest.approx(1e-3) for o in sgan)  # G and D
    assert composed("+experiment=sgan", "optimizer=sgd").system.optimizer._target_ == "torch.optim.SGD"


def test_schedule_on_an_experiment_without_schedules_is_an_error_naming_those_with_them() -> None:
    with_schedules = experiments_with_schedules()
    assert with_schedules == ["cv_ethucy", "evolvegraph_ethucy", "pecnet_ethucy", "sgan_ethucy", "stgcnn_ethucy"]
    with pytest.raises(ValueError) as err:
        check_schedule(composed("+experiment=sgan", "schedule=cpu"))
    assert str(err.value) == (
        "schedule=cpu but experiment 'sgan' defines no schedules: (it would change nothing); experiments "
        "with schedules: cv_ethucy, evolvegraph_ethucy, pecnet_ethucy, sgan_ethucy, stgcnn_ethucy")
    check_schedule(composed("+experiment=sgan"))  # the default schedule is fine everywhere
    check_schedule(composed("+experiment=sgan_ethucy", "schedule=cpu"))
    with pytest.raises(ValueError, match=r"schedule=fast; experiment 'sgan_ethucy' has schedules \['cpu', 'paper'\]"):
        check_schedule(composed("+experiment=sgan_ethucy", "schedule=fast"))


def test_schedule_error_stops_the_run_before_any_data(tmp_path: Path, capsys) -> None:
    with pytest.raises(SystemExit) as exit_info:
        run_in_process(SEARCHPATH, "+experiment=tiny_a", "schedule=cpu", f"hydra.run.dir={tmp_path}")
    assert exit_info.value.code != 0
    assert "experiment 'tiny_a' defines no schedules" in capsys.readouterr().err


def test_train_false_without_a_checkpoint_is_an_error_before_any_data() -> None:
    with pytest.raises(ValueError) as err:
        check_run_settings(composed("+experiment=tiny_a", "train=false"))
    assert str(err.value) == ("train=false needs ckpt_path= (the checkpoint to test); expected ckpt_path=PATH "
                              "or ckpt_path=last")
    check_run_settings(composed("+experiment=tiny_a", "train=false", "test=false"))  # nothing to test: fine


@pytest.mark.parametrize("model", MODELS)
def test_every_model_config_runs_one_smoke_batch_on_its_own(model: str, tmp_path: Path, capsys) -> None:
    """`model=NAME` without an experiment (trainer defaults, gradient clipping on) trains a batch,
    validates and tests; S-GAN's manual optimisation drops Lightning's clipping with a warning."""
    run_in_process(SEARCHPATH, f"model={model}", "data=scenes", "logger=none", "+trainer.fast_dev_run=1",
                   "~callbacks.progress_bar", f"hydra.run.dir={tmp_path}")
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["model"] == model and metrics["config"]["trainer"]["gradient_clip_val"] == 1.0
    assert metrics["test/N1/ADE/all"] > 0 and metrics["test/N20/minADE/all"] <= metrics["test/N1/ADE/all"] + 1e-6
    if model == "sgan":
        captured = capsys.readouterr()
        assert "trainer.gradient_clip_val=1.0 is not used" in captured.out + captured.err


@pytest.mark.parametrize(("epochs", "every", "expected"), [(25, 5, None), (1, 5, 1), (12, 8, 4), (10, 1, None), (18, 35, 18)])
def test_the_last_epoch_always_validates(epochs, every, expected):
    """A recipe validating every 5 epochs, shortened by a debug preset or a sweep, still validates
    at its last epoch (the best checkpoint must exist and see the end of training)."""
    from omegaconf import OmegaConf

    from loki_exp.models.cv import ConstantVelocity
    from loki_exp.pipeline import trainer_settings_for

    cfg = OmegaConf.create({"max_epochs": epochs, "check_val_every_n_epoch": every})
    settings = trainer_settings_for(ConstantVelocity(), cfg)
    assert settings.get("check_val_every_n_epoch") == expected
    chosen = expected or every
    assert epochs % chosen == 0
