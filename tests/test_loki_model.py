"""The LOKI model: it learns, it does not leak the future, and its ablation switches do what they say."""

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf
from scenes import fit_one_batch, make_batch, make_scene

from loki_exp.data import schema
from loki_exp.data.batch import SceneBatch, collate_scenes
from loki_exp.models.goal_cvae import GoalCVAE
from loki_exp.models.goal_selection import kmeans_goals
from loki_exp.models.loki import LokiModel, inverse_frequency_weights, oracle_intentions
from loki_exp.models.scene_graph_decoder import IntentionRows

CONF = Path(__file__).resolve().parents[1] / "conf"


def model(seed: int = 0, **kwargs) -> LokiModel:
    torch.manual_seed(seed)
    return LokiModel(**kwargs).eval()


def predict(net: LokiModel, batch: SceneBatch, num_samples: int = 1, seed: int = 0) -> torch.Tensor:
    torch.manual_seed(seed)
    return net.predict(batch, num_samples).traj


def constant_velocity(batch: SceneBatch) -> torch.Tensor:
    steps = torch.arange(1, batch.t_fut + 1, dtype=torch.float32)
    return batch.last_obs_pos[:, None] + batch.obs_vel[:, -1, None] * batch.dt * steps[None, :, None]


def ade(pred: torch.Tensor, batch: SceneBatch) -> float:
    return (pred - batch.fut_pos).norm(dim=-1).mean().item()


def neighbour_pair(batch: SceneBatch) -> tuple[int, int]:
    """(receiver, sender) of the first agent->agent edge."""
    send, recv = batch.edge_index_aa[:, 0].tolist()
    return recv, send


def test_persistence_bias_raises_the_last_observed_actions_logit_outside_training_only():
    is_vehicle = torch.tensor([True, True, False, True, False])
    last = torch.tensor([0, 1, 1, 1, 0])  # Moving / Stopped for vehicles, Moving / Stopped for pedestrians
    agents = IntentionRows.of(is_vehicle, last, torch.float32)
    h = torch.randn(5, 80)
    biased = model(seed=0, vehicle_persistence_bias=2.5, pedestrian_persistence_bias=-1.0).decoder
    plain_v, plain_p = biased.intention_logits(h, agents)
    biased_v, biased_p = biased.persistence_biased(plain_v, plain_p, agents)
    assert torch.allclose(biased_v - plain_v, 2.5 * torch.tensor([[1.0, 0, 0, 0, 0, 0, 0, 0], [0, 1.0, 0, 0, 0, 0, 0, 0],
                                                                  [0, 1.0, 0, 0, 0, 0, 0, 0]]))
    assert torch.allclose(biased_p - plain_p, -1.0 * torch.tensor([[0, 1.0, 0, 0, 0], [1.0, 0, 0, 0, 0]]))
    biased.train()  # in training the logits are left as they are
    assert all(a is b for a, b in zip(biased.persistence_biased(plain_v, plain_p, agents), (plain_v, plain_p)))


def test_persistence_bias_changes_the_predicted_intentions_and_only_with_the_switch_the_trajectories():
    batch = make_batch(seed=0)
    plain = model(seed=0)
    outputs = {}
    for in_decoder in (False, True):
        net = model(seed=0, vehicle_persistence_bias=12.0, persistence_bias_in_decoder=in_decoder)
        torch.manual_seed(0)
        outputs[in_decoder] = net.predict(batch, 1)
    torch.manual_seed(0)
    reference = plain.predict(batch, 1)
    vehicles = batch.agent_type == schema.VEHICLE
    assert torch.equal(outputs[False].traj, reference.traj)  # the rollout saw the unbiased intentions
    assert not torch.allclose(outputs[True].traj[:, vehicles], reference.traj[:, vehicles])
    assert torch.equal(outputs[False].pedestrian_intent_logits, reference.pedestrian_intent_logits)
    assert not torch.allclose(outputs[False].vehicle_intent_logits, reference.vehicle_intent_logits)


# --------------------------------------------------------------------------------- learning
def test_overfits_one_batch_far_below_constant_velocity():
    batch = make_batch(seed=0)
    net = model().train()
    losses = fit_one_batch(net, batch, steps=200, lr=2e-3)[-1]
    net.eval()
    reference = ade(constant_velocity(batch), batch)
    assert reference > 1.0  # the scenes turn: constant velocity is a real, beatable reference
    assert ade(predict(net, batch), batch) < 0.5 * reference  # N = 1: the CVAE's mode goal (measured ~0.4x)
    assert set(losses) == {"gpn_kl", "gpn_goal", "gpn_mode", "intent", "traj", "traj_pos", "total"}

    # The decoder follows its goal: a goal moved by 5 m moves the predicted endpoint with it.
    with torch.no_grad():
        frame, cv_step = net.frames(batch)
        context, goal = net.encode_observation(batch, frame), net.ground_truth_goal(batch, frame, cv_step)
        ends = []
        for shift in (0.0, 5.0):  # in each agent's frame, as the decoder's velocities
            ends.append(net.decode_goals(batch, context, (goal + shift)[None], frame, cv_step).velocity.sum(dim=1))
        along = ((ends[1] - ends[0]) @ torch.tensor([1.0, 1.0]) / math.sqrt(2)).mean()
        # measured 0.28 of the shift (0.4 before the decoder became a residual on constant velocity,
        # whose goal is relative to the constant-velocity endpoint); untrained it is ~0
        assert along > 0.2 * 5 * math.sqrt(2)
    # and the 20 sampled goals give 20 different futures
    spread = predict(net, batch, 20)[:, :, -1].std(dim=0).norm(dim=-1)  # [A] metres
    # every agent's 20 futures differ; a few slow pedestrians' barely (their unit is 0.25 m, and a
    # deterministic batch needs no spread), on average by decimetres (measured 0.10 m)
    assert spread.min() > 0 and spread.mean() > 0.05


def test_total_is_the_weighted_sum_of_the_terms():
    net = model(lambda_gpn=2.0, lambda_intent=100.0, lambda_traj=200.0, alpha_kl=1.0, alpha_goal=1.0,
                alpha_mode=0.5, position_weight=0.25).train()
    torch.manual_seed(3)
    terms = net.loss(make_batch(seed=1))
    gpn = terms["gpn_kl"] + terms["gpn_goal"] + 0.5 * terms["gpn_mode"]
    expected = 2 * gpn + 100 * terms["intent"] + 200 * (terms["traj"] + 0.25 * terms["traj_pos"])
    assert torch.allclose(terms["total"], expected)
    assert all(torch.isfinite(v) for v in terms.values()) and terms["intent"] > 0


def test_position_term_is_the_ade_of_the_decoded_ground_truth_goal_in_model_units():
    batch = make_batch(seed=4)
    net = model(goal_teacher_forcing=1.0, intention_dropout=0.0).train()  # no dropout: two passes agree
    terms = net.loss(batch)
    frame, cv_step = net.frames(batch)
    context, goal = net.encode_observation(batch, frame), net.ground_truth_goal(batch, frame, cv_step)
    out = net.decode_goals(batch, context, goal[None], frame, cv_step)
    world = batch.last_obs_pos[:, None] + frame.to_world(out.velocity.cumsum(dim=1))
    scale = torch.where(batch.agent_type == schema.VEHICLE, net.vehicle_scale, net.pedestrian_scale)
    ade_units = ((world - batch.fut_pos).norm(dim=-1) / scale[:, None]).mean()  # every agent has a full future
    assert torch.allclose(terms["traj_pos"], ade_units, atol=1e-4)


def test_teacher_forcing_per_agent_type_picks_each_agents_decoder_goal(monkeypatch):
    """Vehicles at rate 0 follow their z = 0 goal, pedestrians at rate 1 their ground-truth goal."""
    batch = make_batch(seed=4)
    net = model(goal_teacher_forcing=0.0, pedestrian_goal_teacher_forcing=1.0).train()
    seen = []
    decode = net.decode_goals
    monkeypatch.setattr(net, "decode_goals", lambda b, c, goals, f, v: seen.append(goals[0]) or decode(b, c, goals, f, v))
    net.loss(batch)
    with torch.no_grad():
        frame, cv_step = net.frames(batch)
        context = net.encode_observation(batch, frame)
        truth = net.ground_truth_goal(batch, frame, cv_step)
        mode = net.goal_proposal.sample(context, 1, 0.0)[0]
    is_ped = batch.agent_type == schema.PEDESTRIAN
    assert is_ped.any() and (~is_ped).any() and batch.fut_valid[:, -1].all()
    torch.testing.assert_close(seen[0][is_ped], truth[is_ped])
    torch.testing.assert_close(seen[0][~is_ped], mode[~is_ped])


def test_pedestrians_own_mode_weight_drops_only_their_mode_error():
    """pedestrian_alpha_mode = 0 at alpha_mode = 1: the total is the one without the term plus the
    vehicles' squared z = 0 goal errors, summed and divided by every loss agent with a goal."""
    batch = make_batch(seed=4)
    is_ped = batch.agent_type == schema.PEDESTRIAN
    assert is_ped.any() and (~is_ped).any()

    def total(**kwargs) -> torch.Tensor:
        net = model(**kwargs).train()
        torch.manual_seed(7)
        return net.loss(batch)["total"]

    net = model()
    with torch.no_grad():
        frame, cv_step = net.frames(batch)
        context = net.encode_observation(batch, frame)
        error = (net.goal_proposal.sample(context, 1, 0.0)[0] - net.ground_truth_goal(batch, frame, cv_step)).pow(2).sum(-1)
    mask = batch.has_loss & batch.fut_valid[:, -1]
    vehicles_only = error[mask & ~is_ped].sum() / mask.sum()
    torch.testing.assert_close(total(alpha_mode=1.0, pedestrian_alpha_mode=0.0), total(alpha_mode=0.0) + vehicles_only)
    torch.testing.assert_close(total(alpha_mode=1.0, pedestrian_alpha_mode=1.0), total(alpha_mode=1.0))


def test_euclidean_mode_distance_is_the_root_of_the_squared_one_for_one_agent():
    batch = make_batch(seed=5, num_scenes=1, num_agents=1, num_roads=1)
    squared, euclidean = (model(mode_distance=d).train().loss(batch)["gpn_mode"] for d in ("squared", "euclidean"))
    assert torch.allclose(euclidean, squared.sqrt(), atol=1e-4)
    with pytest.raises(ValueError, match="mode_distance"):
        model(mode_distance="l1")


def test_gpn_kl_is_the_mean_over_loss_agents_of_the_gaussian_kl():
    batch = make_batch(seed=2)
    has_loss = batch.has_loss.clone()
    has_loss[::2] = False
    batch = batch.replace(has_loss=has_loss)
    net = model().train()
    terms = net.loss(batch)
    mu, logvar = net.goal_proposal.posterior(net.encode_observation(batch), net.ground_truth_goal(batch))
    by_hand = 0.5 * (mu.pow(2) + logvar.exp() - 1 - logvar).sum(-1)[has_loss].mean()
    assert torch.allclose(terms["gpn_kl"], by_hand, atol=1e-6)


def test_loss_ignores_agents_without_has_loss():
    batch = make_batch(seed=3)
    has_loss = batch.has_loss.clone()
    has_loss[0] = False
    batch = batch.replace(has_loss=has_loss)
    moved = batch.fut_pos.clone()
    moved[0] += 7.0
    intents = batch.fut_intent.clone()
    intents[0] = 1
    net = model(use_scene_graph=False).train()  # agent 0 cannot influence the others through the graph
    torch.manual_seed(0)
    before = net.loss(batch)
    torch.manual_seed(0)
    after = net.loss(batch.replace(fut_pos=moved, fut_intent=intents))
    for name in ("gpn_kl", "gpn_goal", "intent", "traj"):
        assert torch.allclose(before[name], after[name]), name


# --------------------------------------------------------------------------------- leakage
def test_future_positions_and_intentions_do_not_change_predictions():
    batch = make_batch(seed=4)
    net = model()
    gen = torch.Generator().manual_seed(0)
    future = batch.replace(
        fut_pos=batch.fut_pos + 10 * torch.randn(batch.fut_pos.shape, generator=gen),
        fut_intent=torch.randint(0, 5, batch.fut_intent.shape, generator=gen),
        fut_valid=torch.rand(batch.fut_valid.shape, generator=gen) > 0.5,
    )
    for k in (1, 20):
        torch.manual_seed(1)
        a = net.predict(batch, k)
        torch.manual_seed(1)
        b = net.predict(future, k)
        assert torch.equal(a.traj, b.traj)
        assert torch.equal(a.vehicle_intent_logits, b.vehicle_intent_logits)


def test_absent_observed_frames_are_not_read():
    batch = make_batch(seed=5)
    valid = batch.obs_valid.clone()
    valid[1, :5] = False
    net = model()
    garbage = batch.obs_pos.clone()
    garbage[1, :5] = 123.0
    assert torch.equal(predict(net, batch.replace(obs_valid=valid)), predict(net, batch.replace(obs_valid=valid, obs_pos=garbage)))
    assert not torch.equal(predict(net, batch), predict(net, batch.replace(obs_pos=garbage)))


@pytest.mark.parametrize("traffic_light_input", [False, True, "vehicles"])
def test_signal_flags_are_read_only_with_the_traffic_light_input(traffic_light_input):
    """A red light changes the forecasts of the agents that read the flags, and only theirs (SG off,
    so no agent sees another's state)."""
    batch = make_batch(seed=5)
    assert {schema.VEHICLE, schema.PEDESTRIAN} <= set(batch.agent_type.tolist())
    red = torch.zeros_like(batch.obs_signal)
    red[..., schema.SIGNAL_COLUMNS.index("light_red")] = 1.0
    net = model(traffic_light_input=traffic_light_input, use_scene_graph=False)
    assert net.encoder_past.input_size == 21 + 5 * bool(traffic_light_input)
    moved = (predict(net, batch)[0] != predict(net, batch.replace(obs_signal=red))[0]).flatten(1).any(1)
    vehicle = batch.agent_type == schema.VEHICLE
    assert bool(moved[vehicle].all()) == bool(traffic_light_input)
    assert bool(moved[~vehicle].any()) == (traffic_light_input is True)


def test_an_unknown_traffic_light_input_is_refused():
    with pytest.raises(ValueError, match="traffic_light_input='pedestrians'; expected false, true or 'vehicles'"):
        LokiModel(traffic_light_input="pedestrians")


# --------------------------------------------------------------------------------- ablations
def relabel_actions(batch: SceneBatch) -> SceneBatch:
    vehicle = torch.where(batch.agent_type[:, None] == schema.VEHICLE, 3, batch.obs_vehicle_action)
    pedestrian = torch.where(batch.agent_type[:, None] == schema.PEDESTRIAN, 2, batch.obs_pedestrian_action)
    return batch.replace(obs_vehicle_action=vehicle, obs_pedestrian_action=pedestrian)


def test_without_intention_heads_get_no_gradient_and_actions_are_ignored():
    batch = make_batch(seed=6)
    net = model(use_intention=False).train()
    net.loss(batch)["total"].backward()
    heads = [*net.decoder.vehicle_intention_predictor.parameters(), *net.decoder.pedestrian_intention_predictor.parameters()]
    assert all(p.grad is None for p in heads)
    assert net.decoder.trajectory_predictor[0].weight.grad is not None
    net.eval()
    forecast = net.predict(batch, 1)
    assert forecast.vehicle_intent_logits is None and forecast.pedestrian_intent_logits is None
    assert torch.equal(forecast.traj, predict(net, relabel_actions(batch)))
    # the same weights with IC on do read the actions (so the check above can fail)
    net.use_intention = True
    assert not torch.allclose(predict(net, batch), predict(net, relabel_actions(batch)))


def test_with_intention_the_heads_are_trained_through_both_losses():
    batch = make_batch(seed=6)
    net = model().train()
    net.loss(batch)["traj"].backward()  # the trajectory head is conditioned on the predicted intentions
    assert net.decoder.vehicle_intention_predictor[0].weight.grad.abs().sum() > 0


@pytest.mark.parametrize("use_scene_graph", [False, True])
def test_other_agents_matter_only_with_the_scene_graph(use_scene_graph):
    batch = make_batch(seed=7)
    receiver, sender = neighbour_pair(batch)
    obs = batch.obs_pos.clone()
    obs[sender] += torch.tensor([2.0, -1.0])
    net = model(use_scene_graph=use_scene_graph)
    before, after = predict(net, batch), predict(net, batch.replace(obs_pos=obs))
    changed = not torch.allclose(before[0, receiver], after[0, receiver], atol=1e-6)
    assert changed == use_scene_graph
    others = torch.ones(batch.num_agents, dtype=torch.bool)
    others[sender] = False
    if not use_scene_graph:
        assert torch.equal(before[0, others], after[0, others])


@pytest.mark.parametrize("use_scene_graph", [False, True])
def test_road_nodes_matter_only_with_the_scene_graph(use_scene_graph):
    batch = make_batch(seed=8)
    net = model(use_scene_graph=use_scene_graph)
    moved = batch.replace(road_pos=batch.road_pos + torch.tensor([3.0, 4.0]))
    receivers = batch.edge_index_ra[1].unique()
    before, after = predict(net, batch), predict(net, moved)
    assert receivers.numel() > 0
    assert (not torch.allclose(before[:, receivers], after[:, receivers], atol=1e-6)) == use_scene_graph


def test_scenes_of_a_batch_do_not_interact():
    rng = np.random.default_rng(9)
    scenes = [make_scene(rng, scenario=f"s{i}") for i in range(3)]
    net = model()
    together = predict(net, collate_scenes(scenes, 20.0, 35.0))
    alone = predict(net, collate_scenes(scenes[1:2], 20.0, 35.0))
    first = scenes[0].num_agents
    assert torch.allclose(together[:, first : first + scenes[1].num_agents], alone, atol=1e-5)


# --------------------------------------------------------------------------------- sampling
def test_single_shot_is_deterministic_and_twenty_samples_are_distinct():
    batch = make_batch(seed=10)
    net = model()
    assert torch.equal(predict(net, batch, 1, seed=1), predict(net, batch, 1, seed=2))
    samples = predict(net, batch, 20, seed=1)
    assert samples.shape == (20, batch.num_agents, batch.t_fut, 2)
    endpoints = samples[:, :, -1].transpose(0, 1)  # [A, 20, 2]
    gaps = torch.cdist(endpoints, endpoints) + torch.eye(20) * 1e9
    assert gaps.min() > 0  # untrained, the decoder barely reacts to z; the trained spread is checked in the overfit test
    assert net.truncation_sigma(1) == 0.0 and net.truncation_sigma(20) == pytest.approx(1.5)
    assert model(sigma_multi=1.1).truncation_sigma(20) == pytest.approx(1.1)  # the paper's
    per_type = model(sigma_multi=1.0, pedestrian_sigma_multi=3.0).truncation_sigma(20, torch.tensor([0, 1, 0]))
    assert per_type.tolist() == [1.0, 3.0, 1.0]  # vehicle, pedestrian, vehicle


def twenty_goals_and_their_candidates(**kwargs) -> tuple[LokiModel, SceneBatch, torch.Tensor, torch.Tensor,
                                                               torch.Tensor, torch.Tensor]:
    """(model with 50 candidates, batch, context, cv_step, its 20 goals, the 50 candidates they were
    chosen from), the candidates drawn again from the same seed."""
    batch = make_batch(seed=10)
    net = model(goal_candidates=50, **kwargs)
    frame, cv_step = net.frames(batch)
    context = net.encode_observation(batch, frame)
    torch.manual_seed(3)
    goals = net.sample_goals(batch, context, 20, cv_step)
    torch.manual_seed(3)
    return net, batch, context, cv_step, goals, net.goal_proposal.sample(context, 50, 1.5)


def test_goal_candidates_decode_the_k_means_centres_of_the_candidate_goals():
    net, batch, context, cv_step, goals, candidates = twenty_goals_and_their_candidates()
    torch.testing.assert_close(goals, kmeans_goals(candidates, 20))
    # each centre is the mean of the candidates nearest to it, so it lies inside their spread
    low, high = candidates.min(0).values, candidates.max(0).values
    assert ((goals >= low - 1e-5) & (goals <= high + 1e-5)).all()
    # N = 1 and M <= K keep the paper's draws; a non-positive M is refused
    assert torch.equal(predict(net, batch, 1), predict(model(), batch, 1))
    same_count = model(goal_candidates=20)
    torch.manual_seed(3)
    kept = same_count.sample_goals(batch, context, 20, cv_step)
    torch.manual_seed(3)
    assert torch.equal(kept, net.goal_proposal.sample(context, 20, 1.5))
    with pytest.raises(ValueError, match="goal_candidates"):
        model(goal_candidates=0)


def test_goal_anchors_put_fixed_goals_first_among_the_n_goals():
    """goal_anchors: the N = 1 forecast is the first of the N = 20 (the same decode), the
    constant-velocity endpoint's goal the second, and the other 18 are k-means centres of the
    candidates (the same draw as without anchors); ``stay`` and ``half_constant_velocity`` end at
    the last observed position and half-way to the constant-velocity endpoint."""
    anchors = ["mode", "constant_velocity"]
    net, batch, context, cv_step, goals, candidates = twenty_goals_and_their_candidates(goal_anchors=anchors)
    torch.testing.assert_close(goals[0], net.goal_proposal.sample(context, 1, 0.0)[0])
    assert torch.equal(goals[1], torch.zeros_like(goals[1]))  # the CVAE models the offset from constant velocity
    torch.testing.assert_close(goals[2:], kmeans_goals(candidates, 18))
    torch.testing.assert_close(predict(net, batch, 20)[0], predict(net, batch, 1)[0], atol=1e-5, rtol=0)
    # without goal_relative_to_cv the constant-velocity goal is that endpoint in the agent's frame, model units
    absolute = model(goal_relative_to_cv=False, goal_anchors=["constant_velocity"])
    frame, cv_step = absolute.frames(batch)
    endpoint = absolute.goal_endpoints(batch, absolute.sample_goals(batch, context, 20, cv_step)[:1], frame, cv_step)[0]
    torch.testing.assert_close(endpoint, model_constant_velocity(absolute, batch)[:, -1], atol=1e-4, rtol=0)
    # without candidates the anchors take the place of the first draws; the N = 1 forecast is unchanged
    drawn = model(goal_candidates=None, goal_anchors=["constant_velocity"])
    torch.manual_seed(3)
    first = drawn.sample_goals(batch, context, 20, cv_step)
    torch.manual_seed(3)
    torch.testing.assert_close(first[1:], drawn.goal_proposal.sample(context, 19, 1.5))
    assert torch.equal(predict(drawn, batch, 1), predict(model(goal_candidates=None), batch, 1))
    # as many goals as anchors: the anchors alone
    both = model(goal_anchors=["mode", "constant_velocity"])
    torch.testing.assert_close(both.sample_goals(batch, context, 2, cv_step),
                               torch.stack([both.goal_proposal.sample(context, 1, 0.0)[0], torch.zeros_like(goals[0])]))
    # fewer goals than anchors: the first ones
    three = model(goal_anchors=["mode", "constant_velocity", "stay"])
    torch.testing.assert_close(three.sample_goals(batch, context, 2, cv_step),
                               both.sample_goals(batch, context, 2, cv_step))
    # stay: the endpoint is the last observed position; half_constant_velocity: half-way to the
    # constant-velocity endpoint; with and without goal_relative_to_cv
    for relative in (True, False):
        along = model(goal_relative_to_cv=relative, goal_anchors=["stay", "half_constant_velocity"])
        frame, cv_step = along.frames(batch)
        endpoints = along.goal_endpoints(batch, along.sample_goals(batch, context, 20, cv_step)[:2], frame, cv_step)
        torch.testing.assert_close(endpoints[0], batch.last_obs_pos, atol=1e-4, rtol=0)
        half_way = (batch.last_obs_pos + model_constant_velocity(along, batch)[:, -1]) / 2
        torch.testing.assert_close(endpoints[1], half_way, atol=1e-4, rtol=0)
    with pytest.raises(ValueError, match="goal_anchors"):
        model(goal_anchors=["mode", "mode"])
    with pytest.raises(ValueError, match="goal_anchors"):
        model(goal_anchors=["median"])


def test_mode_intention_goal_trains_the_heads_on_the_z0_decode():
    """``intention_goal: mode``: the intention loss is the one of a decode from the z = 0 goal."""
    batch = make_batch(seed=4)
    net = model(intention_goal="mode", intention_dropout=0.0).train()  # no dropout: two passes agree
    torch.manual_seed(0)
    losses = net.loss(batch)
    frame, cv_step = net.frames(batch)
    context = net.encode_observation(batch, frame)
    with torch.no_grad():
        mode_goal = net.goal_proposal.sample(context, 1, 0.0)
        out = net.decode_goals(batch, context, mode_goal, frame, cv_step)
        torch.testing.assert_close(losses["intent"], net.intention_loss(batch, out))
        # the trajectory term is still the one of the ground-truth goal's decode (the paper's)
        torch.manual_seed(0)
        reference = model(intention_goal="decoder", intention_dropout=0.0).train().loss(batch)
    torch.testing.assert_close(losses["traj"], reference["traj"])
    assert not torch.allclose(losses["intent"], reference["intent"])
    with pytest.raises(ValueError, match="intention_goal"):
        model(intention_goal="sampled")


def test_world_metres_out_translation_invariant():
    batch = make_batch(seed=11)
    shift = torch.tensor([100.0, -50.0])
    moved = batch.replace(obs_pos=batch.obs_pos + shift, road_pos=batch.road_pos + shift, fut_pos=batch.fut_pos + shift)
    net = model()
    assert torch.allclose(predict(net, moved), predict(net, batch) + shift, atol=1e-3)


def test_other_horizons_and_datasets_without_actions():
    """ETH/UCY: 8 observed, 12 predicted frames at 2.5 Hz, no actions (None), lanes unknown (-1)."""
    batch = make_batch(seed=12, t_obs=8, t_fut=12, dt=0.4)
    batch = batch.replace(
        obs_vehicle_action=torch.full_like(batch.obs_vehicle_action, schema.VEHICLE_NONE),
        obs_pedestrian_action=torch.full_like(batch.obs_pedestrian_action, schema.PEDESTRIAN_NONE),
        obs_lane=-torch.ones_like(batch.obs_lane),
        fut_intent=torch.full_like(batch.fut_intent, schema.IGNORE_INTENT),
    )
    net = model().train()
    terms = net.loss(batch)
    assert all(torch.isfinite(v) for v in terms.values()) and terms["intent"] == 0
    assert net.eval().predict(batch, 20).traj.shape == (20, batch.num_agents, 12, 2)


# --------------------------------------------------------------------------------- intentions
def test_inverse_frequency_weights_from_training_samples():
    rng = np.random.default_rng(13)
    scene = make_scene(rng, num_agents=3, t_fut=4)  # agents 1, 2 vehicles, agent 0 a pedestrian
    scene.fut_intent[:] = [[0, 0, 2, schema.PEDESTRIAN_NONE], [0, 0, 0, 4], [1, 1, schema.IGNORE_INTENT, 1]]
    scene.has_loss[:] = [True, True, True]
    other = make_scene(rng, num_agents=3, t_fut=4)
    other.fut_intent[:] = 5
    other.has_loss[:] = False  # never counted
    net = LokiModel(intent_weight_power=1.0)  # the paper's inverse frequency
    net.fit_data_statistics([scene, other])
    # vehicles: Moving 3, Stopped 3, Turn left 1 -> 7 / (3 * n_c); pedestrians: Moving 2, Crossing 1 -> 3 / (2 * n_c)
    vehicle = torch.zeros(8)
    vehicle[[0, 1, 4]] = torch.tensor([7 / 9, 7 / 9, 7 / 3])
    pedestrian = torch.zeros(5)
    pedestrian[[0, 2]] = torch.tensor([3 / 4, 3 / 2])
    assert torch.allclose(net.vehicle_intent_weight, vehicle)
    assert torch.allclose(net.pedestrian_intent_weight, pedestrian)
    assert "vehicle_intent_weight" in net.state_dict()  # checkpoints carry the statistics
    assert inverse_frequency_weights(np.array([2, 0, 6]), ignored=[2]).tolist() == [1.0, 0.0, 0.0]
    tempered = LokiModel(intent_weight_power=0.5)
    tempered.fit_data_statistics([scene, other])
    assert torch.allclose(tempered.vehicle_intent_weight, vehicle.sqrt())


def test_oracle_labels_are_held_between_annotated_frames():
    intents = torch.tensor([[0, 1, 4, 5, 3, 3, 2], [0, 4, 1, 1, 2, 3, schema.PEDESTRIAN_NONE]])
    types = torch.tensor([schema.VEHICLE, schema.PEDESTRIAN])
    ig = schema.IGNORE_INTENT
    assert oracle_intentions(intents, types, 1).tolist() == [[0, 1, 4, 5, 3, 3, 2], [0, ig, 1, 1, 2, 3, ig]]
    assert oracle_intentions(intents, types, 2).tolist() == [[0, 0, 4, 4, 3, 3, 2], [0, 0, 1, 1, 2, 2, ig]]
    assert oracle_intentions(intents, types, 3).tolist() == [[0, 0, 0, 5, 5, 5, 2], [0, 0, 0, 1, 1, 1, ig]]


def test_oracle_predictions_read_only_the_annotated_frames():
    batch = make_batch(seed=14)  # dt 0.2 s: 2.5 Hz -> every 2nd future step
    net = model(oracle_intention_hz=2.5)
    odd, even = batch.fut_intent.clone(), batch.fut_intent.clone()
    vehicles = batch.agent_type == schema.VEHICLE
    odd[vehicles, 1::2] = 3
    even[vehicles, 2::2] = 3
    base = predict(net, batch)
    assert torch.equal(base, predict(net, batch.replace(fut_intent=odd)))
    assert not torch.allclose(base, predict(net, batch.replace(fut_intent=even)))
    with pytest.raises(ValueError, match="exceeds the data rate"):
        predict(model(oracle_intention_hz=20.0), batch)
    with pytest.raises(ValueError, match="use_intention"):
        LokiModel(use_intention=False, oracle_intention_hz=5.0)


# --------------------------------------------------------------------------------- config
def test_config_builds_the_paper_model_and_experiments_set_the_flags():
    net = instantiate(OmegaConf.load(CONF / "model" / "loki.yaml"))
    assert isinstance(net, LokiModel)
    assert (net.lambda_gpn, net.lambda_intent, net.lambda_traj) == (1.0, 100.0, 200.0)
    assert net.decoder.transformer_conv.heads == 1 and net.decoder.transformer_conv.in_channels == 80
    assert [m.out_features for m in net.decoder.trajectory_predictor if hasattr(m, "out_features")] == [80, 40, 2]
    assert net.decoder.trajectory_predictor[0].in_features == 93 and net.encoder_past.input_size == 21
    flags = {}
    for name in ("ours", "ours_ic", "ours_ic_sg", "ours_ic_oracle"):
        cfg = OmegaConf.load(CONF / "experiment" / f"{name}.yaml")
        flags[name] = (cfg.model.use_intention, cfg.model.use_scene_graph, cfg.model.oracle_intention_hz)
    assert flags == {
        "ours": (False, False, None),
        "ours_ic": (True, False, None),
        "ours_ic_sg": (True, True, None),
        "ours_ic_oracle": (True, True, 5.0),
    }
    with pytest.raises(ValueError, match="trajectory_sizes"):
        LokiModel(trajectory_sizes=(80, 40, 2))


# --------------------------------------------------------------------------------- decoder graph
def two_agents_meeting(gap: float = 30.0, step: float = 1.0) -> SceneBatch:
    """Two vehicles on the x axis, ``gap`` m apart, driving at each other at ``step`` m per frame; no roads."""
    rng = np.random.default_rng(0)
    scene = make_scene(rng, num_agents=2, num_roads=0)
    t = np.arange(scene.obs_pos.shape[1] + scene.fut_pos.shape[1], dtype=np.float32) - (scene.obs_pos.shape[1] - 1)
    x = np.stack([t * step, gap - t * step])  # last observed frame: x = 0 and x = gap
    pos = np.stack([x, np.zeros_like(x)], axis=-1)
    scene.obs_pos, scene.fut_pos = pos[:, : scene.obs_pos.shape[1]].copy(), pos[:, scene.obs_pos.shape[1] :].copy()
    scene.agent_type[:] = schema.VEHICLE
    scene.obs_vehicle_action[:] = 0
    scene.obs_pedestrian_action[:] = schema.PEDESTRIAN_NONE
    return collate_scenes([scene], agent_radius=20.0, road_radius=35.0)


def constant_velocity_decoder(net: LokiModel) -> LokiModel:
    """Zero the trajectory head's last layer: with residual velocities every rollout is exactly constant velocity."""
    with torch.no_grad():
        net.decoder.trajectory_predictor[-1].weight.zero_()
        net.decoder.trajectory_predictor[-1].bias.zero_()
    return net


def edges_per_step(net: LokiModel, batch: SceneBatch) -> list[int]:
    """Number of edges the TransformerConv receives at each future step of a N = 1 prediction."""
    counts: list[int] = []
    hook = net.decoder.transformer_conv.register_forward_pre_hook(lambda _, args: counts.append(args[1].shape[1]))
    try:
        net.predict(batch, 1)
    finally:
        hook.remove()
    return counts


def test_per_step_graph_joins_agents_once_they_come_within_the_radius():
    batch = two_agents_meeting()  # 30 m apart, closing at 2 m per frame: 20 m apart before step 5
    assert batch.edge_index_aa.shape[1] == 0  # too far apart at the last observed frame
    net = constant_velocity_decoder(model(graph_per_step=True))
    assert edges_per_step(net, batch) == [0] * 5 + [2] * 20  # |30 - 2k| <= 20 from step 5 on (they pass at 15)
    fixed = constant_velocity_decoder(model(graph_per_step=False))
    assert edges_per_step(fixed, batch) == [0] * batch.t_fut  # the paper-deviating variant never rebuilds


def test_intention_in_state_reaches_the_neighbour_through_the_graph():
    """With SG on, a neighbour's (oracle) intention at step 0 changes an agent's prediction from step 1 on,
    and only through the state the intention is written into (velocities are pure constant velocity here)."""
    batch = two_agents_meeting(gap=10.0, step=0.2)
    other = batch.fut_intent.clone()
    other[1, 0] = 4 if int(other[1, 0]) != 4 else 5  # the sender's intention at step 0 only
    changed = {}
    for in_state in (True, False):
        net = constant_velocity_decoder(model(oracle_intention_hz=5.0, intention_in_state=in_state))
        a, b = net.predict(batch, 1), net.predict(batch.replace(fut_intent=other), 1)
        steps = (a.vehicle_intent_logits[0, 0] - b.vehicle_intent_logits[0, 0]).abs().amax(-1)  # receiver 0
        assert steps[0] == 0  # step 0 is decided before the intention exists
        changed[in_state] = bool(steps[1] > 1e-6)
    assert changed == {True: True, False: False}


@pytest.mark.slow
def test_beats_constant_velocity_on_held_out_scenes_after_a_short_training():
    """Turning agents (tests/scenes.py): after 300 Adam steps on 8 training scenes, N = 1 on 8 other
    scenes of the same kind is better than constant velocity (the reference every table carries)."""
    train = make_batch(seed=100, num_scenes=8)
    held_out = make_batch(seed=200, num_scenes=8)
    net = model().train()
    fit_one_batch(net, train, steps=300, lr=2e-3, clip=1.0)
    net.eval()
    reference = ade(constant_velocity(held_out), held_out)
    assert ade(predict(net, held_out), held_out) < 0.8 * reference


def decoded_from_true_goal(net: LokiModel, batch: SceneBatch) -> torch.Tensor:
    """[A, T, 2] world metres: ``net``'s decode of each agent's ground-truth goal."""
    frame, cv_step = net.frames(batch)
    context, goal = net.encode_observation(batch, frame), net.ground_truth_goal(batch, frame, cv_step)
    out = net.decode_goals(batch, context, goal[None], frame, cv_step)
    return batch.last_obs_pos[:, None] + frame.to_world(out.velocity.cumsum(dim=1))


def straight_line_to_endpoint(batch: SceneBatch) -> torch.Tensor:
    """[A, T, 2]: from the last observed position to the true endpoint in equal steps, by hand."""
    fraction = torch.arange(1, batch.t_fut + 1, dtype=torch.float32) / batch.t_fut
    return batch.last_obs_pos[:, None] + (batch.fut_pos[:, -1] - batch.last_obs_pos)[:, None] * fraction[None, :, None]


def model_constant_velocity(net: LokiModel, batch: SceneBatch) -> torch.Tensor:
    """[A, T, 2]: constant velocity at ``net``'s own averaged velocities (its cv_k_* bases)."""
    steps = torch.arange(1, batch.t_fut + 1, dtype=torch.float32)
    return batch.last_obs_pos[:, None] + net.constant_velocity.velocity(batch)[:, None] * batch.dt * steps[None, :, None]


def test_goal_residual_base_heads_straight_for_the_goal_when_the_head_adds_nothing():
    """residual_base=goal: with a zero trajectory head, decoding the ground-truth goal walks the
    straight line to the true endpoint in equal steps (positions checked against the line by hand)."""
    batch = make_batch(seed=6)
    net = constant_velocity_decoder(model(residual_base="goal"))
    torch.testing.assert_close(decoded_from_true_goal(net, batch), straight_line_to_endpoint(batch), atol=1e-4, rtol=0)
    with pytest.raises(ValueError, match="residual_base"):
        model(residual_base="straight")


def test_pedestrians_can_head_for_the_goal_while_vehicles_keep_constant_velocity():
    """pedestrian_residual_base=goal: with a zero trajectory head, decoding the ground-truth goal walks
    each pedestrian the straight line to its endpoint and each vehicle at its constant velocity."""
    batch = make_batch(seed=6)
    pedestrian = batch.agent_type == schema.PEDESTRIAN
    assert pedestrian.any() and (~pedestrian).any()
    net = constant_velocity_decoder(model(pedestrian_residual_base="goal"))
    world, line, cv = decoded_from_true_goal(net, batch), straight_line_to_endpoint(batch), model_constant_velocity(net, batch)
    torch.testing.assert_close(world[pedestrian], line[pedestrian], atol=1e-4, rtol=0)
    torch.testing.assert_close(world[~pedestrian], cv[~pedestrian], atol=1e-4, rtol=0)
    with pytest.raises(ValueError, match="pedestrian_residual_base='straight'"):
        model(pedestrian_residual_base="straight")

    # goal_when_moving: the same for pedestrians at or above the speed, constant velocity below it.
    speed = net.constant_velocity.velocity(batch).norm(dim=-1)
    threshold = float(speed[pedestrian].median())
    moving = constant_velocity_decoder(model(pedestrian_residual_base="goal_when_moving", goal_base_min_speed=threshold))
    world = decoded_from_true_goal(moving, batch)
    walking = pedestrian & (speed >= threshold)
    assert walking.any() and (pedestrian & ~walking).any()
    torch.testing.assert_close(world[walking], line[walking], atol=1e-4, rtol=0)
    torch.testing.assert_close(world[~walking], cv[~walking], atol=1e-4, rtol=0)
