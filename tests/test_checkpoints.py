"""Evaluation and resume cannot be fooled by a checkpoint of another model or shape, and never
unpickle arbitrary objects from a checkpoint (weights_only)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from loki_exp.evaluate import main as evaluate_main
from loki_exp.pipeline import IDENTITY_KEY
from test_main import SEARCHPATH, run_in_process


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A tiny-model run and an S-GAN run (one epoch each on the test scenes)."""
    base = tmp_path_factory.mktemp("runs")
    run_in_process(SEARCHPATH, "+experiment=tiny_a", "trainer.max_epochs=1", "logger=none", f"hydra.run.dir={base / 'tiny'}")
    run_in_process(SEARCHPATH, "+experiment=sgan", "data=scenes", "trainer.max_epochs=1", "logger=none",
                   "+trainer.limit_train_batches=1", f"hydra.run.dir={base / 'sgan'}")
    return {"tiny": base / "tiny", "sgan": base / "sgan"}


def test_checkpoints_record_the_model_they_hold(runs: dict[str, Path]) -> None:
    record = torch.load(runs["tiny"] / "checkpoints" / "last.ckpt", weights_only=True)[IDENTITY_KEY]
    assert record["model"] == "tiny_model.TinyModel" and record["experiment"] == "tiny_a"
    assert record["model_config"]["noise"] == 0.25


def test_evaluate_with_another_models_checkpoint_names_both_models(runs: dict[str, Path], capsys) -> None:
    other = runs["sgan"] / "checkpoints" / "last.ckpt"
    assert evaluate_main([str(runs["tiny"]), "--ckpt", str(other)]) == 2
    err = capsys.readouterr().err
    assert f"checkpoint {other} holds a SocialGAN (experiment 'sgan') model" in err
    assert f"but the config of {runs['tiny']} builds a TinyModel (experiment 'tiny_a')" in err


def test_evaluate_with_a_checkpoint_of_another_shape_names_the_tensors_and_settings(runs: dict[str, Path],
                                                                                   capsys) -> None:
    assert evaluate_main([str(runs["tiny"]), "--ckpt", "last", "--stage", "val", "--set", "model.t_fut=30"]) == 2
    err = capsys.readouterr().err
    assert "holds a TinyModel (experiment 'tiny_a') whose weights do not fit the TinyModel" in err
    assert "model.correction.weight: [50, 2] in the checkpoint, [60, 2] built" in err
    assert "model settings differ: t_fut=25 in the checkpoint vs 30" in err
    assert not (runs["tiny"] / "evaluations").exists()  # nothing was scored or written


def test_resume_from_another_models_checkpoint_fails_before_training(runs: dict[str, Path], tmp_path: Path,
                                                                      capsys) -> None:
    other = runs["sgan"] / "checkpoints" / "last.ckpt"
    with pytest.raises(SystemExit) as exit_info:
        run_in_process(SEARCHPATH, "+experiment=tiny_a", f"ckpt_path={other}", f"hydra.run.dir={tmp_path}")
    assert exit_info.value.code != 0
    assert "holds a SocialGAN (experiment 'sgan') model, but the run's config builds a TinyModel" in capsys.readouterr().err
    assert not (tmp_path / "checkpoints").exists()


class _Payload:
    """An object whose unpickling has a side effect (what weights_only must never run)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_checkpoints_are_loaded_weights_only(runs: dict[str, Path], tmp_path: Path, capsys) -> None:
    checkpoint = torch.load(runs["tiny"] / "checkpoints" / "last.ckpt", weights_only=True)
    marker = tmp_path / "unpickled"
    checkpoint["extra"] = _Payload(marker)
    tampered = tmp_path / "tampered.ckpt"
    torch.save(checkpoint, tampered)
    assert evaluate_main([str(runs["tiny"]), "--ckpt", str(tampered), "--out", str(tmp_path / "m.json")]) == 2
    assert f"checkpoint {tampered} cannot be loaded as plain weights" in capsys.readouterr().err
    assert not marker.exists()


def test_last_checkpoint_follows_every_epoch_not_only_improving_ones(tmp_path: Path) -> None:
    """ckpt_path=last must resume from the latest epoch: with lr 0 no epoch after the first improves
    the monitored metric, and Lightning's own save_last would have kept epoch 0's last.ckpt."""
    run_in_process(SEARCHPATH, "+experiment=tiny_a", "trainer.max_epochs=3", "system.lr=0.0", "logger=none",
                   f"hydra.run.dir={tmp_path}")
    last = torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=True)
    assert (last["epoch"], last["global_step"]) == (2, 12)  # 3 epochs of 4 batches
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == ["best-epoch000.ckpt", "last.ckpt"]
