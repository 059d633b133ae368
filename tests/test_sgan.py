"""S-GAN: pooling and variety loss against hand computations, the alternating D/G steps, overfitting,
sampling, masks, scene isolation, and a fit through ForecastSystem (manual optimisation)."""

from __future__ import annotations

import lightning as L
import pytest
import torch
from scenes import make_batch
from tiny_model import RandomScenes

from loki_exp.data import schema
from loki_exp.data.batch import SceneBatch
from loki_exp.data.datamodule import SceneDataModule
from loki_exp.metrics import sample_errors
from loki_exp.models.sgan import PoolHiddenNet, SocialGAN
from loki_exp.system import ForecastSystem


def pedestrian_batch(seed: int = 0, num_scenes: int = 4, scale: float = 0.25) -> SceneBatch:
    """make_batch at 8 -> 12 frames, shrunk to walking speeds, every agent a pedestrian (ETH/UCY-like)."""
    b = make_batch(seed, num_scenes=num_scenes, t_obs=8, t_fut=12, num_agents=4)
    return b.replace(obs_pos=b.obs_pos * scale, fut_pos=b.fut_pos * scale, obs_vel=b.obs_vel * scale,
                     agent_type=torch.full_like(b.agent_type, schema.PEDESTRIAN),
                     fut_intent=torch.full_like(b.fut_intent, schema.IGNORE_INTENT))  # S-GAN reads no intentions


def optimizers(model: SocialGAN, lr: float = 1e-3) -> dict[str, torch.optim.Optimizer]:
    return {name: torch.optim.Adam(params, lr=lr) for name, params in model.optimizer_groups().items()}


def test_pooling_is_the_max_over_each_scenes_agents() -> None:
    torch.manual_seed(0)
    pool = PoolHiddenNet(embedding_dim=4, h_dim=3, bottleneck_dim=5, final_relu=False)
    h, pos = torch.randn(5, 3), torch.randn(5, 2)
    scene = torch.tensor([0, 0, 1, 1, 1])
    out = pool(h, pos, scene)
    for i in range(5):  # P_i = max_j MLP([W (p_j - p_i), h_j]), j over i's scene, j = i included
        peers = (scene == scene[i]).nonzero().flatten()
        feat = pool.mlp(torch.cat([pool.embed(pos[peers] - pos[i]), h[peers]], -1))
        torch.testing.assert_close(out[i], feat.max(0).values)


@pytest.mark.parametrize("faithful", [False, True])
def test_variety_loss_takes_each_windows_best_sample(faithful: bool) -> None:
    batch = pedestrian_batch(num_scenes=2)
    model = SocialGAN(faithful=faithful)
    _, fut_disp, mask = model._targets(batch)
    offsets = batch.fut_pos - batch.last_obs_pos[:, None]
    truth = fut_disp if faithful else offsets
    # sample 0 is off by 1 m in x everywhere in scene 0, exact in scene 1; sample 1 the reverse, by 2 m
    shift = torch.zeros(2, batch.num_agents, 12, 2)
    shift[0, batch.scene == 0, :, 0] = 1.0
    shift[1, batch.scene == 1, :, 0] = 2.0
    pred = truth[None] + shift
    pred_disp = pred if faithful else torch.diff(pred, dim=2, prepend=torch.zeros_like(pred[:, :, :1]))
    loss = model.variety_loss(batch, pred_disp, fut_disp, mask)
    # each window's min is 0 (sample 1 for scene 0, sample 0 for scene 1), per-window ratio 0
    assert loss.item() == pytest.approx(0.0, abs=1e-5)
    shift[1] = 3.0  # now sample 0 is best in both: scene 0 error 1 m^2 per step, scene 1 error 0
    pred = truth[None] + shift
    pred_disp = pred if faithful else torch.diff(pred, dim=2, prepend=torch.zeros_like(pred[:, :, :1]))
    loss = model.variety_loss(batch, pred_disp, fut_disp, mask)
    # scene 0: sum over agents/steps of 1 / (agents * steps) = 1; scene 1: 0 -> sum 1 (faithful), mean 0.5
    assert loss.item() == pytest.approx(1.0 if faithful else 0.5, rel=1e-5)


def test_variety_loss_by_type_takes_each_agent_types_best_sample_in_a_mixed_window() -> None:
    """``variety_by_type``: one window of two pedestrians and two vehicles: sample 0 is exact for the pedestrians and
    1 m off for the vehicles, sample 1 the reverse. Each type's group takes its exact sample, so the
    loss is 0 (one group for the whole window would leave 0.5 m^2 per agent step either way)."""
    batch = pedestrian_batch(num_scenes=1).replace(agent_type=torch.tensor([schema.PEDESTRIAN] * 2 + [schema.VEHICLE] * 2))
    model = SocialGAN(variety_by_type=True)
    _, fut_disp, mask = model._targets(batch)
    shift = torch.zeros(2, 4, 12, 2)
    shift[0, 2:, :, 0] = shift[1, :2, :, 0] = 1.0
    pred = (batch.fut_pos - batch.last_obs_pos[:, None])[None] + shift
    pred_disp = torch.diff(pred, dim=2, prepend=torch.zeros_like(pred[:, :, :1]))
    assert model.variety_loss(batch, pred_disp, fut_disp, mask).item() == pytest.approx(0.0, abs=1e-5)
    paper = SocialGAN()  # one group per window: either sample leaves half its agents 1 m off
    assert paper.variety_loss(batch, pred_disp, fut_disp, mask).item() == pytest.approx(0.5, rel=1e-5)
    shift[1, 2:, :, 0] = 1.0  # sample 1 is now off for everyone: the vehicles still have sample 0's 1 m
    pred = (batch.fut_pos - batch.last_obs_pos[:, None])[None] + shift
    pred_disp = torch.diff(pred, dim=2, prepend=torch.zeros_like(pred[:, :, :1]))
    assert model.variety_loss(batch, pred_disp, fut_disp, mask).item() == pytest.approx(0.5, rel=1e-5)


def test_alternates_two_discriminator_batches_and_one_generator_batch() -> None:
    torch.manual_seed(0)
    batch = pedestrian_batch()
    model = SocialGAN(d_steps=2, g_steps=1)
    opts = optimizers(model)
    snapshot = lambda m: torch.cat([p.detach().flatten().clone() for p in m.parameters()])
    updated = []
    for _ in range(6):
        g0, d0 = snapshot(model.generator), snapshot(model.discriminator)
        terms = model.manual_training_step(batch, opts, lambda loss: loss.backward())
        g_moved = not torch.equal(g0, snapshot(model.generator))
        d_moved = not torch.equal(d0, snapshot(model.discriminator))
        assert g_moved != d_moved
        updated.append("G" if g_moved else "D")
        assert ("variety" in terms) == g_moved and ("d_loss" in terms) == d_moved
    assert updated == ["D", "D", "G", "D", "D", "G"] and int(model.batches_seen) == 6


def test_faithful_discriminator_scores_are_non_negative() -> None:
    torch.manual_seed(0)
    seq = torch.randn(64, 20, 2)
    assert (SocialGAN(faithful=True).discriminator(seq) >= 0).all()  # the original's ReLU on the logit
    assert (SocialGAN(faithful=False).discriminator(seq) < 0).any()


@pytest.mark.parametrize("pooling", [False, True])
def test_overfits_one_batch(pooling: bool) -> None:
    torch.manual_seed(0)
    batch = pedestrian_batch(num_scenes=4)
    model = SocialGAN(pooling=pooling, best_k=5, faithful=True)
    opts = optimizers(model, lr=3e-3)

    def min_ade() -> float:
        return sample_errors(model.predict(batch, 20).traj, batch.fut_pos, batch.fut_valid)[0].min(0).values.mean().item()

    start = min_ade()
    for _ in range(240):  # 80 generator steps
        model.manual_training_step(batch, opts, lambda loss: loss.backward())
    assert min_ade() < 0.3 * start


def test_samples_are_distinct_and_n1_is_the_zero_noise_mode() -> None:
    torch.manual_seed(0)
    batch = pedestrian_batch()
    model = SocialGAN(noise_mix="ped")
    traj = model.predict(batch, 20).traj
    assert traj.shape == (20, batch.num_agents, 12, 2)
    flat = traj.reshape(20, -1)
    assert torch.cdist(flat, flat).add(torch.eye(20)).min() > 1e-4
    torch.testing.assert_close(model.predict(batch, 1).traj, model.predict(batch, 1).traj)
    # global noise: one z per scene, so two agents of a scene move together across samples
    z = SocialGAN(noise_mix="global")._noise(batch, 3)  # [K, A, noise_dim]
    same_noise = (z[:, :, None] == z[:, None]).all(-1).all(0)
    assert torch.equal(same_noise, batch.scene[:, None] == batch.scene[None])


@pytest.mark.parametrize("pooling", [False, True])
def test_invalid_frames_and_other_scenes_change_nothing(pooling: bool) -> None:
    batch = pedestrian_batch(num_scenes=3)
    model = SocialGAN(pooling=pooling)
    obs_valid = batch.obs_valid.clone()
    obs_valid[1, :5] = False
    masked = batch.replace(obs_valid=obs_valid)
    garbage = batch.obs_pos.clone()
    garbage[1, :5] = torch.tensor([1e4, -3e3])

    def sampled(b: SceneBatch) -> torch.Tensor:
        torch.manual_seed(5)
        return model.predict(b, 4).traj

    torch.testing.assert_close(sampled(masked.replace(obs_pos=garbage)), sampled(masked))
    fut_valid = batch.fut_valid.clone()
    fut_valid[2, 6:] = False
    fut = batch.fut_pos.clone()
    fut[2, 6:] = 77.0
    lossy = batch.replace(fut_valid=fut_valid)

    def variety(b: SceneBatch) -> float:
        torch.manual_seed(5)
        return model.generator_loss(b)["variety"].item()

    assert variety(lossy) == pytest.approx(variety(lossy.replace(fut_pos=fut)))
    other = batch.scene != 0
    moved = batch.obs_pos.clone()
    moved[~other] += torch.tensor([3.0, -2.0])  # scene 0 moves: with pooling, only its own agents see it
    torch.testing.assert_close(sampled(batch.replace(obs_pos=moved))[:, other], sampled(batch)[:, other])


def test_trains_and_tests_through_forecast_system_with_two_optimisers(tmp_path) -> None:
    torch.manual_seed(0)
    data = SceneDataModule(RandomScenes(num_train=8, num_val=2, num_test=2), batch_size=2, oversample=False)
    system = ForecastSystem(SocialGAN(best_k=3), optimizer=lambda p: torch.optim.Adam(p, lr=1e-3),
                            num_samples=(1, 4), protocol="joint")
    trainer = L.Trainer(max_epochs=1, limit_val_batches=0, logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False, default_root_dir=tmp_path,
                        accelerator="cpu")
    trainer.fit(system, datamodule=data)
    assert int(system.model.batches_seen) == 4 and len(trainer.optimizers) == 2
    trainer.test(system, datamodule=data, verbose=False)
    assert system.results["test"]["test/N4/minADE/all"] <= system.results["test"]["test/N1/ADE/all"]


def test_cv_base_makes_a_zero_output_layer_the_constant_velocity_reference() -> None:
    from loki_exp.models.cv import ConstantVelocity

    torch.manual_seed(0)
    batch = make_batch(4, num_scenes=2, t_obs=15, t_fut=25, num_agents=4)
    for cv_base, expected in ((True, ConstantVelocity(1, 5).predict(batch, 1).traj),
                              (False, batch.last_obs_pos[None, :, None].expand(1, -1, 25, 2))):
        model = SocialGAN(noise_mix="ped", cv_base=cv_base).eval()
        torch.nn.init.zeros_(model.generator.hidden2pos.weight)
        torch.nn.init.zeros_(model.generator.hidden2pos.bias)
        for samples in (1, 3):  # whatever the noise, every step is the base
            traj = model.predict(batch, samples).traj
            torch.testing.assert_close(traj, expected.expand(samples, -1, -1, -1))
