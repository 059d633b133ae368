"""Metrics against values computed by hand on tiny tensors (masks, categories, all three protocols)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from loki_exp.data import schema
from loki_exp.data.batch import Forecast, SceneBatch, collate_scenes
from loki_exp.metrics import (
    KDE_BANDWIDTH_FLOOR, KDE_LOG_PDF_LOWER_BOUND, ForecastMetrics, IntentionAccuracy, SampleQuality,
    TrajectoryErrors, kde_log_density, sample_errors,
)
from scenes import make_scene

PED, VEH = schema.PEDESTRIAN, schema.VEHICLE
CAT = {name: i for i, name in enumerate(schema.CATEGORIES)}


def along_x(*dists: float) -> list[list[float]]:
    """A 2-step trajectory whose distance to the origin at each step is ``dists``."""
    return [[d, 0.0] for d in dists]


def hand_batch() -> tuple[SceneBatch, torch.Tensor]:
    """Two scenes, five agents, two future steps, ground truth at the origin, K = 2 samples.

    Scene 0: agent 0 pedestrian, agent 1 vehicle (turn). Scene 1: agent 2 vehicle (lane change),
    agent 3 a cut-in target (no loss: never scored), agent 4 a context agent (not a target).
    Distances per (agent, sample) are chosen so the three protocols give different answers.
    """
    rng = np.random.default_rng(0)
    samples = [make_scene(rng, num_agents=2, t_fut=2), make_scene(rng, num_agents=3, t_fut=2)]
    batch = collate_scenes(samples, agent_radius=20.0, road_radius=35.0)
    category = torch.zeros(5, len(schema.CATEGORIES), dtype=torch.bool)
    category[0, CAT["pedestrian"]] = True
    category[1, CAT["vehicle"]] = category[1, CAT["turn"]] = True
    category[2, CAT["vehicle"]] = category[2, CAT["lane_change"]] = True
    category[3, CAT["vehicle"]] = True
    batch = batch.replace(
        fut_pos=torch.zeros(5, 2, 2),
        fut_valid=torch.tensor([[1, 1], [1, 1], [1, 1], [1, 1], [1, 0]], dtype=torch.bool),
        agent_type=torch.tensor([PED, VEH, VEH, VEH, VEH]),
        is_target=torch.tensor([1, 1, 1, 1, 0], dtype=torch.bool),
        has_loss=torch.tensor([1, 1, 1, 0, 0], dtype=torch.bool),
        category=category,
        fut_intent=torch.tensor([[2, 2], [4, 0], [3, schema.VEHICLE_NONE], [6, 6], [0, 0]]),
    )
    traj = torch.tensor([
        # sample 0                      (ADE, FDE) per agent
        [along_x(0, 2),  # agent 0     (1, 2)
         along_x(1.2, 1.2),  # agent 1 (1.2, 1.2)
         along_x(4, 4),  # agent 2     (4, 4)
         along_x(100, 100),  # agent 3 (cut-in; would flip scene 1's joint choice if counted)
         along_x(50, 50)],  # agent 4  (context)
        # sample 1
        [along_x(2, 1),  # agent 0     (1.5, 1)
         along_x(1, 1),  # agent 1     (1, 1)
         along_x(2, 8),  # agent 2     (5, 8)
         along_x(0, 0),
         along_x(0, 0)],
    ])
    return batch, traj


def trajectory_results(protocol: str, traj: torch.Tensor, batch: SceneBatch) -> dict[str, float]:
    metric = TrajectoryErrors(protocol)
    metric.update(traj, batch)
    return {k: v.item() for k, v in metric.compute().items()}


def test_sample_errors_use_the_last_valid_step_and_mean_over_valid_steps() -> None:
    traj = torch.tensor([[along_x(1, 5), along_x(3, 4)]])  # K=1, A=2
    ade, fde = sample_errors(traj, torch.zeros(2, 2, 2), torch.tensor([[True, False], [True, True]]))
    assert ade.tolist() == [[1.0, 3.5]]
    assert fde.tolist() == [[1.0, 4.0]]


@pytest.mark.parametrize(
    ("protocol", "expected"),
    [
        # per agent: ADE min over samples, FDE min over samples, independently
        ("per_agent", {"pedestrian": (1.0, 1.0), "vehicle": (2.5, 2.5), "turn": (1.0, 1.0),
                       "lane_change": (4.0, 4.0), "all": (2.0, 2.0)}),
        # joint (S-GAN), one group per scene and agent type: each group here has one scored agent
        # (scene 1's cut-in and context agents are ignored; else agent 3 would flip its choice), so
        # the choice is per agent; the mixed groups are test_joint_protocol_groups_by_scene_and_type's
        ("joint", {"pedestrian": (1.0, 1.0), "vehicle": (2.5, 2.5), "turn": (1.0, 1.0),
                   "lane_change": (4.0, 4.0), "all": (2.0, 2.0)}),
        # endpoint (PECNet): agent 0 -> sample 1 (ADE 1.5), agent 1 -> sample 1, agent 2 -> sample 0
        ("endpoint", {"pedestrian": (1.5, 1.0), "vehicle": (2.5, 2.5), "turn": (1.0, 1.0),
                      "lane_change": (4.0, 4.0), "all": (6.5 / 3, 2.0)}),
    ],
)
def test_best_of_n_protocols_match_hand_values(protocol: str, expected: dict[str, tuple[float, float]]) -> None:
    batch, traj = hand_batch()
    got = trajectory_results(protocol, traj, batch)
    for group, (ade, fde) in expected.items():
        assert got[f"ADE/{group}"] == pytest.approx(ade), group
        assert got[f"FDE/{group}"] == pytest.approx(fde), group
    assert [got[f"count/{g}"] for g in ("pedestrian", "vehicle", "lane_change", "turn", "all")] == [1, 2, 1, 1, 3]


def test_joint_protocol_groups_by_scene_and_type() -> None:
    """One scene, pedestrians a and b and vehicle c, two samples (ADE = FDE = the distance):
    sample 0 gives 1 / 3 / 10 m, sample 1 2 / 1 / 20 m. The pedestrians' sum picks sample 1
    (3 < 4 m): 2 and 1 m, mean 1.5 m, where a per-agent choice gives 1.0 m and a sum over the whole
    scene (14 < 23 m, the vehicle's choice) 2.0 m; the vehicle keeps sample 0 (10 m)."""
    batch = collate_scenes([make_scene(np.random.default_rng(1), num_agents=3, t_fut=2)],
                           agent_radius=20.0, road_radius=35.0)
    category = torch.zeros(3, len(schema.CATEGORIES), dtype=torch.bool)
    category[[0, 1], CAT["pedestrian"]] = category[2, CAT["vehicle"]] = True
    batch = batch.replace(fut_pos=torch.zeros(3, 2, 2), fut_valid=torch.ones(3, 2, dtype=torch.bool),
                          agent_type=torch.tensor([PED, PED, VEH]), is_target=torch.ones(3, dtype=torch.bool),
                          has_loss=torch.ones(3, dtype=torch.bool), category=category)
    traj = torch.tensor([[along_x(d, d) for d in distances] for distances in ((1, 3, 10), (2, 1, 20))],
                        dtype=torch.float32)
    got = trajectory_results("joint", traj, batch)
    assert (got["ADE/pedestrian"], got["FDE/pedestrian"]) == (pytest.approx(1.5), pytest.approx(1.5))
    assert (got["ADE/vehicle"], got["FDE/vehicle"]) == (pytest.approx(10.0), pytest.approx(10.0))
    assert trajectory_results("per_agent", traj, batch)["ADE/pedestrian"] == pytest.approx(1.0)


def test_single_sample_ade_fde_and_empty_category_is_nan() -> None:
    batch, traj = hand_batch()
    got = trajectory_results("per_agent", traj[:1], batch)
    assert got["ADE/all"] == pytest.approx((1 + 1.2 + 4) / 3)
    assert got["FDE/all"] == pytest.approx((2 + 1.2 + 4) / 3)
    no_turns = batch.replace(category=batch.category.clone().index_fill_(1, torch.tensor([CAT["turn"]]), False))
    got = trajectory_results("per_agent", traj[:1], no_turns)
    assert math.isnan(got["ADE/turn"]) and got["count/turn"] == 0


def intention_logits(batch: SceneBatch) -> tuple[torch.Tensor, torch.Tensor]:
    """Logits whose argmax is the hand-chosen class per (sample, agent, step)."""
    veh_pred = torch.tensor([
        [[0, 0], [0, 0], [3, 3], [6, 6], [0, 0]],  # sample 0
        [[0, 0], [4, 1], [5, 5], [6, 6], [0, 0]],  # sample 1
    ])
    ped_pred = torch.tensor([
        [[2, 0], [0, 0], [0, 0], [0, 0], [0, 0]],
        [[2, 2], [0, 0], [0, 0], [0, 0], [0, 0]],
    ])
    one_hot = lambda p, c: torch.nn.functional.one_hot(p, c).float() * 5.0
    return one_hot(veh_pred, schema.NUM_VEHICLE_INTENTS), one_hot(ped_pred, schema.NUM_PEDESTRIAN_INTENTS)


def test_intention_accuracy_step_accuracy_and_confusion_by_hand() -> None:
    batch, traj = hand_batch()
    veh, ped = intention_logits(batch)
    metrics = ForecastMetrics(num_samples=2, horizon=2, protocol="per_agent", extra_protocols=("joint",))
    metrics.update(Forecast(traj=traj, vehicle_intent_logits=veh, pedestrian_intent_logits=ped), batch)
    got = metrics.results()
    # per-agent minADE picks sample 0 for agents 0 and 2, sample 1 for agent 1. Vehicle frames scored:
    # agent 1 (gt 4, 0; pred 4, 1) and agent 2 frame 1 (gt 3, pred 3; frame 2's gt is None)
    assert got["intent_acc/vehicle"].item() == pytest.approx(2 / 3)
    assert got["intent_acc_step/vehicle/01"].item() == pytest.approx(1.0)
    assert got["intent_acc_step/vehicle/02"].item() == pytest.approx(0.0)
    assert got["intent_count/vehicle"].item() == 3
    confusion = got["intent_confusion/vehicle"]
    assert confusion[4, 4] == 1 and confusion[0, 1] == 1 and confusion[3, 3] == 1 and confusion.sum() == 3
    # pedestrian agent 0, sample 0: gt (2, 2), pred (2, 0)
    assert got["intent_acc/pedestrian"].item() == pytest.approx(0.5)
    assert got["minADE/all"].item() == pytest.approx(2.0)
    assert got["minADE_joint/all"].item() == pytest.approx(2.0)  # one scored agent per (scene, type) group
    # the endpoint protocol picks sample 1 for agent 0, whose pedestrian intentions are both right
    metrics = ForecastMetrics(num_samples=2, horizon=2, protocol="endpoint")
    metrics.update(Forecast(traj=traj, vehicle_intent_logits=veh, pedestrian_intent_logits=ped), batch)
    assert metrics.results()["intent_acc/pedestrian"].item() == pytest.approx(1.0)


def test_models_without_intentions_get_the_same_keys_with_nan_accuracy() -> None:
    batch, traj = hand_batch()
    metrics = ForecastMetrics(num_samples=1, horizon=2, protocol="per_agent")
    metrics.update(Forecast(traj=traj[:1]), batch)
    keys = metrics.results()
    assert "ADE/all" in keys and not any("_per_agent" in k for k in keys)  # N = 1: no protocol
    for agent_type in ("vehicle", "pedestrian"):
        assert math.isnan(keys[f"intent_acc/{agent_type}"].item())
        assert math.isnan(keys[f"intent_acc_step/{agent_type}/02"].item())
        assert keys[f"intent_count/{agent_type}"].item() == 0
        assert keys[f"intent_confusion/{agent_type}"].sum().item() == 0


def test_every_protocol_is_also_named_and_the_primary_is_the_plain_key() -> None:
    batch, traj = hand_batch()
    metrics = ForecastMetrics(num_samples=2, horizon=2, protocol="joint", extra_protocols=("per_agent", "endpoint"))
    metrics.update(Forecast(traj=traj), batch)
    keys = metrics.results()
    for group in ("all", "pedestrian"):
        for name in ("minADE", "minFDE"):
            assert keys[f"{name}/{group}"].item() == keys[f"{name}_joint/{group}"].item()
            assert {f"{name}_{p}/{group}" for p in ("per_agent", "joint", "endpoint")} <= set(keys)
    assert keys["minADE_per_agent/all"].item() <= keys["minADE_joint/all"].item()


def test_sum_states_merge_like_a_ddp_reduction() -> None:
    """Two processes' states summed equal one process that saw every scene (dist_reduce_fx='sum')."""
    rng = np.random.default_rng(3)
    scenes = [make_scene(rng, num_agents=4, t_fut=5) for _ in range(4)]
    full = collate_scenes(scenes, 20.0, 35.0)
    halves = [collate_scenes(scenes[:2], 20.0, 35.0), collate_scenes(scenes[2:], 20.0, 35.0)]
    traj = full.fut_pos[None] + torch.randn(3, full.num_agents, 5, 2, generator=torch.Generator().manual_seed(0))
    for protocol in ("per_agent", "joint", "endpoint"):
        whole = TrajectoryErrors(protocol)
        whole.update(traj, full)
        parts = [TrajectoryErrors(protocol), TrajectoryErrors(protocol)]
        parts[0].update(traj[:, :8], halves[0])
        parts[1].update(traj[:, 8:], halves[1])
        parts[0].merge_state(parts[1])
        for key, value in whole.compute().items():
            assert parts[0].compute()[key].item() == pytest.approx(value.item(), nan_ok=True), (protocol, key)
    prob = torch.softmax(torch.randn(3, full.num_agents, generator=torch.Generator().manual_seed(1)), 0)
    whole, parts = SampleQuality(), [SampleQuality(), SampleQuality()]
    whole.update(traj, full, prob)
    parts[0].update(traj[:, :8], halves[0], prob[:, :8])
    parts[1].update(traj[:, 8:], halves[1], prob[:, 8:])
    parts[0].merge_state(parts[1])
    for key, value in whole.compute().items():
        assert parts[0].compute()[key].item() == pytest.approx(value.item(), nan_ok=True), key


def test_wrong_class_count_is_a_clear_error() -> None:
    batch, _ = hand_batch()
    metric = IntentionAccuracy("vehicle", horizon=2)
    with pytest.raises(ValueError, match="vehicle intention logits have 5 classes, expected 8"):
        metric.update(torch.zeros(1, 5, 2, 5), batch, torch.zeros(5, dtype=torch.long))


# ------------------------------------------------------------------- intentions: scored classes only
def test_unscored_classes_are_never_predicted_even_with_the_largest_logit() -> None:
    batch, traj = hand_batch()
    veh, ped = intention_logits(batch)
    cut_in = schema.VEHICLE_INTENTS.index("Cut in")
    veh[..., cut_in] += 10.0  # untrained logits that would win every argmax
    veh[..., schema.VEHICLE_NONE] += 9.0
    ped[..., schema.PEDESTRIAN_NONE] += 10.0
    metrics = ForecastMetrics(num_samples=2, horizon=2, protocol="per_agent")
    metrics.update(Forecast(traj=traj, vehicle_intent_logits=veh, pedestrian_intent_logits=ped), batch)
    got = metrics.results()
    # the same scores as with plain logits (test above): the scored classes' argmax is unchanged
    assert got["intent_acc/vehicle"].item() == pytest.approx(2 / 3)
    assert got["intent_acc/pedestrian"].item() == pytest.approx(0.5)
    assert got["intent_confusion/vehicle"][:, cut_in:].sum().item() == 0
    assert got["intent_confusion/pedestrian"][:, schema.PEDESTRIAN_NONE].sum().item() == 0


def test_balanced_accuracy_is_the_mean_recall_of_the_scored_classes_present() -> None:
    batch, traj = hand_batch()
    # scored vehicle frames: agent 1 gt (0, 0), agent 2 gt (0, 3); all predicted Moving (0)
    # -> accuracy 3/4, recall Moving 3/3 and Lane change 0/1 -> balanced accuracy 1/2.
    # pedestrian agent 0: gt (1, 2), predicted (1, 1) -> accuracy 1/2, recalls 1 and 0 -> 1/2
    batch = batch.replace(fut_intent=torch.tensor([[1, 2], [0, 0], [0, 3], [6, 6], [4, 4]]))
    veh = torch.nn.functional.one_hot(torch.zeros(1, 5, 2, dtype=torch.long), schema.NUM_VEHICLE_INTENTS).float()
    ped = torch.nn.functional.one_hot(torch.ones(1, 5, 2, dtype=torch.long), schema.NUM_PEDESTRIAN_INTENTS).float()
    metrics = ForecastMetrics(num_samples=1, horizon=2, protocol="per_agent")
    metrics.update(Forecast(traj=traj[:1], vehicle_intent_logits=veh, pedestrian_intent_logits=ped), batch)
    got = metrics.results()
    assert got["intent_acc/vehicle"].item() == pytest.approx(0.75)
    assert got["intent_bacc/vehicle"].item() == pytest.approx(0.5)
    assert got["intent_acc/pedestrian"].item() == pytest.approx(0.5)
    assert got["intent_bacc/pedestrian"].item() == pytest.approx(0.5)


# ---------------------------------------------------- miss rate, Brier-minFDE, KDE NLL (beyond the paper)
def sample_quality(traj: torch.Tensor, batch: SceneBatch, prob: torch.Tensor | None = None) -> dict[str, float]:
    metric = SampleQuality()
    metric.update(traj, batch, prob)
    return {k: v.item() for k, v in metric.compute().items()}


GROUP_AGENTS = {"pedestrian": [0], "vehicle": [1, 2], "turn": [1], "lane_change": [2], "all": [0, 1, 2]}


def test_miss_rate_and_brier_min_fde_by_hand_per_category() -> None:
    batch, traj = hand_batch()
    # per-agent min FDE (scored agents 0, 1, 2): 1 (sample 1), 1 (sample 1), 4 (sample 0); only agent 2 misses
    got = sample_quality(traj, batch)
    for group, miss in {"pedestrian": 0.0, "vehicle": 0.5, "turn": 0.0, "lane_change": 1.0, "all": 1 / 3}.items():
        assert got[f"miss_rate/{group}"] == pytest.approx(miss), group
    # no sample probabilities: p = 1/2, so (1 - p)² = 0.25 on top of every min FDE
    for group, brier in {"pedestrian": 1.25, "vehicle": 2.75, "turn": 1.25, "lane_change": 4.25, "all": 2.25}.items():
        assert got[f"brier_minFDE/{group}"] == pytest.approx(brier), group
    # chosen samples' probabilities 0.8, 0.1, 0.7 -> penalties 0.04, 0.81, 0.09
    prob = torch.tensor([[0.2, 0.9, 0.7, 0.5, 0.5], [0.8, 0.1, 0.3, 0.5, 0.5]])
    got = sample_quality(traj, batch, prob)
    for group, brier in {"pedestrian": 1.04, "vehicle": 2.95, "turn": 1.81, "lane_change": 4.09,
                         "all": 6.94 / 3}.items():
        assert got[f"brier_minFDE/{group}"] == pytest.approx(brier), group


def test_single_sample_has_miss_rate_and_brier_but_no_kde() -> None:
    batch, traj = hand_batch()
    got = sample_quality(traj[:1], batch)  # FDE 2 (not a miss: > 2 m only), 1.2, 4; p = 1
    assert got["miss_rate/all"] == pytest.approx(1 / 3) and got["miss_rate/pedestrian"] == 0.0
    assert got["brier_minFDE/all"] == pytest.approx((2 + 1.2 + 4) / 3)
    assert all(math.isnan(got[f"kde_nll/{g}"]) for g in GROUP_AGENTS)


def test_kde_log_density_of_two_samples_by_hand() -> None:
    # samples (±1, 0), ground truth at the origin: covariance diag(2, 0), Scott 2^(-1/3), floor 0.1 m
    # -> kernel variances hx = 2^(2/3) + 0.01, hy = 0.01; both kernels give the same density
    traj = torch.tensor([[[[1.0, 0.0]]], [[[-1.0, 0.0]]]])  # [K=2, A=1, T=1, 2]
    hx, hy = 2 ** (2 / 3) + 0.01, 0.01
    expected = -0.5 / hx - math.log(2 * math.pi) - 0.5 * math.log(hx * hy)  # = -0.0825
    got = kde_log_density(traj, torch.zeros(1, 1, 2), floor=0.1)
    assert got.item() == pytest.approx(expected, rel=1e-9)
    assert got.item() == pytest.approx(-0.0825, abs=1e-4)
    # correlated samples (1, 1) and (-1, -1), ground truth (1, -1), floor 0.5 m: H = s [[1, 1], [1, 1]] + f² I
    # with s = 2 * 2^(-1/3), whose eigenvalues are 2s + f² along (1, 1) and f² along (1, -1)
    traj = torch.tensor([[[[1.0, 1.0]]], [[[-1.0, -1.0]]]])
    s, f2 = 2 * 2 ** (-1 / 3), 0.25

    def log_kernel(dx: float, dy: float) -> float:  # ground truth minus kernel centre, in the eigenbasis
        maha = (dx + dy) ** 2 / 2 / (2 * s + f2) + (dx - dy) ** 2 / 2 / f2
        return -0.5 * maha - math.log(2 * math.pi) - 0.5 * math.log((2 * s + f2) * f2)

    expected = math.log((math.exp(log_kernel(0.0, -2.0)) + math.exp(log_kernel(2.0, 0.0))) / 2)
    got = kde_log_density(traj, torch.tensor([[[1.0, -1.0]]]), floor=0.5)
    assert got.item() == pytest.approx(expected, rel=1e-9)


def on_axis_kde_nll(s: list[float], floor: float = KDE_BANDWIDTH_FLOOR) -> float:
    """NLL of the origin under the KDE of samples on the x axis at ``s`` (a 1-D closed form)."""
    k = len(s)
    mean = sum(s) / k
    hx = sum((v - mean) ** 2 for v in s) / (k - 1) * k ** (-1 / 3) + floor**2
    density = sum(math.exp(-0.5 * v * v / hx) for v in s) / k / (2 * math.pi * math.sqrt(hx * floor**2))
    return -max(math.log(density), KDE_LOG_PDF_LOWER_BOUND)


def test_kde_nll_per_category_by_hand_and_the_trajectron_clamp() -> None:
    batch, traj = hand_batch()
    got = sample_quality(traj, batch)
    per_agent = [  # mean over each agent's two steps of the samples' x positions (ground truth at 0)
        (on_axis_kde_nll([0, 2]) + on_axis_kde_nll([2, 1])) / 2,
        on_axis_kde_nll([1.2, 1.0]),
        (on_axis_kde_nll([4, 2]) + on_axis_kde_nll([4, 8])) / 2,
    ]
    for group, agents in GROUP_AGENTS.items():
        expected = sum(per_agent[a] for a in agents) / len(agents)
        assert got[f"kde_nll/{group}"] == pytest.approx(expected, rel=1e-6), group  # float32 inputs
    # identical samples (a deterministic model): the kernel is the 0.1 m floor alone. A sample on the
    # ground truth gives NLL log(2π 0.01) = -2.77; one 1.2 m or more off, log-density < -20: clamped to 20
    same = sample_quality(traj[:1].expand(3, -1, -1, -1), batch)
    on_target = math.log(2 * math.pi * 0.01)
    assert same["kde_nll/pedestrian"] == pytest.approx((on_target + 20.0) / 2)  # steps 0 m and 2 m off
    assert same["kde_nll/vehicle"] == pytest.approx(20.0)
    assert same["kde_nll/all"] == pytest.approx(((on_target + 20.0) / 2 + 40.0) / 3)


def test_new_metric_keys_exist_at_every_n_for_every_model() -> None:
    batch, traj = hand_batch()
    keys = {}
    for n in (1, 2):
        metrics = ForecastMetrics(num_samples=n, horizon=2, protocol="per_agent")
        metrics.update(Forecast(traj=traj[:n]), batch)
        keys[n] = metrics.results()
        for group in GROUP_AGENTS:
            assert {f"miss_rate/{group}", f"brier_minFDE/{group}", f"kde_nll/{group}"} <= set(keys[n])
        for agent_type in ("vehicle", "pedestrian"):
            assert math.isnan(keys[n][f"intent_bacc/{agent_type}"].item())
    assert math.isnan(keys[1]["kde_nll/all"].item()) and math.isfinite(keys[2]["kde_nll/all"].item())
