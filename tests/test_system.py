"""ForecastSystem: trains through the model interface, logs every term, resumes exactly."""

from __future__ import annotations

from pathlib import Path

import lightning as L
import pytest
import torch
from torch import nn

from loki_exp.callbacks import EpochSeed
from loki_exp.data.datamodule import EpochSeededSampler, SceneDataModule, StepShard
from loki_exp.system import ForecastSystem
from scenes import make_batch
from tiny_model import RandomScenes, TinyModel


def datamodule(oversample: bool = True) -> SceneDataModule:
    return SceneDataModule(RandomScenes(num_train=12, num_val=2, num_test=2), batch_size=4, oversample=oversample)


def trainer(tmp: Path, max_epochs: int, **kwargs) -> L.Trainer:
    callbacks = [EpochSeed(seed=5), L.pytorch.callbacks.ModelCheckpoint(dirpath=tmp / "ckpt", save_last=True)]
    return L.Trainer(
        default_root_dir=tmp, max_epochs=max_epochs, accelerator="cpu", logger=False, callbacks=callbacks,
        enable_progress_bar=False, enable_model_summary=False, limit_val_batches=1, num_sanity_val_steps=1,
        **kwargs,
    )


def system(lr: float = 1e-2) -> ForecastSystem:
    L.seed_everything(5)
    return ForecastSystem(TinyModel(noise=0.5), optimizer=lambda p: torch.optim.Adam(p, lr=lr))


def test_resume_from_mid_training_checkpoint_matches_uninterrupted_run(tmp_path: Path) -> None:
    full = system()
    trainer(tmp_path / "full", 4).fit(full, datamodule=datamodule())

    first = system()
    trainer(tmp_path / "part", 2).fit(first, datamodule=datamodule())
    last = tmp_path / "part" / "ckpt" / "last.ckpt"
    assert last.is_file()
    resumed = system(lr=1e-2)
    torch.nn.init.normal_(resumed.model.correction.weight)  # weights must come from the checkpoint
    trainer(tmp_path / "part", 4).fit(resumed, datamodule=datamodule(), ckpt_path=str(last))

    assert not torch.equal(first.model.correction.weight, full.model.correction.weight)  # it did train on
    for name, value in full.model.state_dict().items():
        assert torch.equal(value, resumed.model.state_dict()[name]), name


def test_fit_learns_statistics_logs_every_loss_term_and_improves_ade(tmp_path: Path) -> None:
    sys_ = system(lr=3e-2)
    dm = datamodule(oversample=False)
    t = trainer(tmp_path, 1)
    t.validate(sys_, datamodule=dm)
    before = sys_.results["val"]["val/N1/ADE/all"]
    t = trainer(tmp_path, 15)
    t.fit(sys_, datamodule=dm)
    assert sys_.model.mean_speed.item() > 0  # fit_data_statistics ran on the training windows
    for key in ("train/loss/total_epoch", "train/loss/traj_epoch", "train/loss/intent_epoch",
                "val/loss/traj", "val/N1/ADE/all", "val/N20/minADE/pedestrian", "val/N1/intent_acc/vehicle"):
        assert key in t.logged_metrics, key
    after = sys_.results["val"]["val/N1/ADE/all"]
    assert after < 0.7 * before
    assert sys_.results["val"]["val/N20/minADE/all"] <= sys_.results["val"]["val/N20/minADE_joint/all"]


class TwoGroupModel(TinyModel):
    """A model with two optimiser groups and its own alternating step (the S-GAN pattern)."""

    manual_optimization = True

    def optimizer_groups(self) -> dict[str, list[nn.Parameter]]:
        return {"trajectory": list(self.correction.parameters()),
                "intent": list(self.vehicle_head.parameters()) + list(self.pedestrian_head.parameters())}

    def manual_training_step(self, batch, optimizers, backward):
        self.seen_groups = sorted(optimizers)
        losses = self.loss(batch)
        for name, term in (("trajectory", "traj"), ("intent", "intent")):
            optimizers[name].zero_grad()
            backward(losses[term], retain_graph=True)
            optimizers[name].step()
        return {k: v.detach() for k, v in losses.items()}


def test_manual_optimisation_gets_one_optimizer_per_group(tmp_path: Path) -> None:
    model = TwoGroupModel()
    sys_ = ForecastSystem(model, optimizer=lambda p: torch.optim.SGD(p, lr=1e-3))
    head_before = model.vehicle_head.weight.detach().clone()
    corr_before = model.correction.weight.detach().clone()
    trainer(tmp_path, 1).fit(sys_, datamodule=datamodule())
    assert model.seen_groups == ["intent", "trajectory"]
    assert not torch.equal(head_before, model.vehicle_head.weight)
    assert not torch.equal(corr_before, model.correction.weight)


def test_several_groups_without_manual_optimisation_is_an_error() -> None:
    model = TinyModel()
    model.optimizer_groups = lambda: {"a": [model.correction.weight], "b": [model.vehicle_head.weight]}
    with pytest.raises(ValueError, match="manual_optimization"):
        ForecastSystem(model).configure_optimizers()


def test_wrong_forecast_shape_is_reported() -> None:
    sys_ = ForecastSystem(TinyModel(), horizon=25)
    batch = make_batch()
    sys_.model.predict = lambda b, n: type(TinyModel.predict(sys_.model, b, n))(traj=torch.zeros(n, 1, 25, 2))
    with pytest.raises(ValueError, match=r"predict returned traj of shape \(1, 1, 25, 2\), expected \(1, 12, 25, 2\)"):
        sys_.validation_step(batch, 0)


def test_bev_plots_reach_tensorboard_and_summary_table_shows_the_numbers(tmp_path: Path) -> None:
    from rich.console import Console
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    from loki_exp.callbacks import BEVPlotLogger, summary_table

    logger = L.pytorch.loggers.TensorBoardLogger(tmp_path, name="tb", version="")
    t = L.Trainer(default_root_dir=tmp_path, max_epochs=1, accelerator="cpu", logger=logger,
                  callbacks=[BEVPlotLogger(num_scenes=2, num_samples=3)], enable_progress_bar=False,
                  enable_model_summary=False, limit_train_batches=1, limit_val_batches=1, num_sanity_val_steps=0)
    sys_ = system()
    t.fit(sys_, datamodule=datamodule())
    events = EventAccumulator(str(tmp_path / "tb"), size_guidance={"images": 0})
    events.Reload()
    assert {"val/bev/scene_0", "val/bev/scene_1"} <= set(events.Tags()["images"])

    results = {"test/N1/ADE/pedestrian": 0.61, "test/N1/count/pedestrian": 8.0, "test/N20/minADE/pedestrian": 0.34,
               "test/N1/ADE/turn": float("nan"), "test/N1/intent_acc/vehicle": 0.875}
    console = Console(width=150, record=True)
    console.print(summary_table(results))
    text = console.export_text()
    assert "0.610" in text and "0.340" in text and "87.5" in text
    assert [line.split("│")[2].strip() for line in text.splitlines() if line.startswith("│ turn")] == ["-"]


def test_bev_plots_leave_the_validation_numbers_as_they_are(tmp_path: Path) -> None:
    """The plots sample their own futures after the first batch, in a forked generator: the later
    batches' N-sample draws, so the validation numbers, are the same with TensorBoard and without."""
    from loki_exp.callbacks import BEVPlotLogger

    scores = []
    for name in ("plain", "tb"):
        logger = L.pytorch.loggers.TensorBoardLogger(tmp_path, name=name, version="") if name == "tb" else False
        t = L.Trainer(default_root_dir=tmp_path, accelerator="cpu", logger=logger, enable_progress_bar=False,
                      enable_model_summary=False, callbacks=[EpochSeed(seed=5), BEVPlotLogger(num_scenes=1)])
        sys_ = system()
        t.validate(sys_, datamodule=SceneDataModule(RandomScenes(num_train=4, num_val=6, num_test=2), batch_size=4,
                                                    eval_batch_size=2), verbose=False)
        scores.append({k: v for k, v in sys_.results["val"].items() if "minADE" in k and v == v})
    assert len(scores[0]) > 3 and scores[0] == scores[1]
    assert (tmp_path / "tb").is_dir()


class DataParallelTrainer:
    """What the data module reads of a trainer: its place among ``world_size`` processes."""

    def __init__(self, world_size: int, global_rank: int) -> None:
        self.world_size, self.global_rank, self.current_epoch = world_size, global_rank, 0


def test_data_parallel_processes_split_each_step_and_score_each_window_once() -> None:
    dm = SceneDataModule(RandomScenes(num_train=12, num_val=5, num_test=3), batch_size=4, eval_batch_size=2)
    dm.setup()
    shards = {}
    for rank in (0, 1):
        dm.trainer = DataParallelTrainer(2, rank)
        assert dm.train_dataloader().batch_size == 2  # 4 scenes per step over two processes
        loader = dm.val_dataloader()
        shards[rank] = list(loader.sampler)
        assert sum(batch.num_scenes for batch in loader) == len(shards[rank])
    assert shards == {0: [0, 2, 4], 1: [1, 3]}  # no window repeated to even out the shares
    dm.trainer = DataParallelTrainer(3, 0)
    with pytest.raises(ValueError, match="batch_size=4 scenes per step cannot be split over 3"):
        dm.train_dataloader()



def test_step_shards_deal_each_step_with_near_equal_agents() -> None:
    sizes = [9, 1, 5, 5, 2, 8, 3, 3, 4]  # agents of each window
    shards = [StepShard(EpochSeededSampler(9, seed=0), sizes, batch_size=6, num_replicas=2, rank=r) for r in (0, 1)]
    # By hand: largest first to the process with fewer agents and room left: 9 -> 0, 8 -> 1, 5 -> 1,
    # 5 -> 0, 2 -> 1 (now full), 1 -> 0: 15 agents each, in the step's order.
    assert shards[0].deal([0, 1, 2, 3, 4, 5]) == [[0, 1, 3], [2, 4, 5]]
    assert shards[0].deal([7]) == [[7], [7]]  # a last step shorter than the processes is padded
    for epoch in (0, 3):
        order = EpochSeededSampler(9, seed=0)
        order.set_epoch(epoch)
        steps = [list(order)[i:i + 6] for i in (0, 6)]
        for shard in shards:
            shard.set_epoch(epoch)
        dealt = [list(shard) for shard in shards]
        assert [len(d) for d in dealt] == [len(shard) for shard in shards] == [5, 4]
        first = [d[:3] for d in dealt]
        assert sorted(first[0] + first[1]) == sorted(steps[0])  # a step's scenes: the single process's
        assert sorted(dealt[0][3:] + dealt[1][3:]) == sorted(steps[1])
        loads = [sum(sizes[i] for i in f) for f in first]
        assert abs(loads[0] - loads[1]) <= max(sizes)


def test_data_parallel_training_loaders_see_each_step_of_a_single_process() -> None:
    dm = SceneDataModule(RandomScenes(num_train=12, num_val=2, num_test=2), batch_size=4)
    dm.setup()
    dm.trainer = DataParallelTrainer(1, 0)
    order = list(dm.train_dataloader().sampler)
    single = [sorted(order[i:i + 4]) for i in range(0, 12, 4)]
    halves = []
    for rank in (0, 1):
        dm.trainer = DataParallelTrainer(2, rank)
        loader = dm.train_dataloader()
        assert isinstance(loader.sampler, StepShard)
        dealt = list(loader.sampler)
        halves.append([dealt[i:i + 2] for i in range(0, 6, 2)])
    assert [sorted(a + b) for a, b in zip(*halves)] == single
