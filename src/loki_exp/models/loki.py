"""The LOKI model (Girase et al., ICCV 2021, §4 and supplement §B/§C): joint trajectory and intention forecasting.

Per agent i (all scenes of a batch in one graph, K goal samples stacked as K copies of it):

1. **Observation encoder** (supplement Table "encoder_past"): GRUCell(21 → 64) over the observed
   frames, input = [position relative to the last observed one (2), vehicle-action one-hot (8),
   pedestrian-action one-hot (5), lane flags (6; 1/0, −1 unknown, as given)]; frames where the
   agent is absent leave the state unchanged. Output c_i (64).
2. **Long-term goal proposal network** (:class:`GoalCVAE`; 2→8→16→16, 80→8→50→32, 80→1024→512→1024→2):
   training conditions on the ground-truth endpoint G_i; test samples G_i ~ D([c_i, z]) with the
   truncation trick z ~ N(0, σ²), σ = 0 for N = 1, σ = 1.1 for N = 20 in the paper (here 1.5, and
   2.0 for pedestrians, below).
3. **Scene graph + prediction module** (:class:`~loki_exp.models.scene_graph_decoder.SceneGraphDecoder`),
   decoder state h_i⁰ = [c_i, E_d(G_i)] (80), for each future step k:

   * edge attributes e_ij = MLP(8 → 16 → 16)(Δp_ij, v_j, v_i, v_j − v_i), recomputed from the current
     (predicted) positions and velocities;
   * message passing, one single-head TransformerConv(80, 80, edge_dim=16) over agent and road
     entrance/exit nodes:  h̃_i = W1 h_i + Σ_j α_ij (W2 x_j + W6 e_ij);
   * intentions  P(I_i^k) = softmax(MLP_veh(h̃_i)) (80→256→128→8) or softmax(MLP_ped(h̃_i)) (80→256→128→5);
   * velocity    V̂_i^k = MLP_traj([h̃_i, ι_i^k]) (93 → 80 → 40 → 2), p_i^{k+1} = p_i^k + V̂_i^k;
   * GRUCell update h_i^{k+1} = GRU([V̂_i^k, p_i^{k+1}, G_i − p_i^{k+1}, ι_i^k], h̃_i) (hidden 80).

Loss: L = λ1 L_GPN + λ2 L_int + λ3 L_traj with L_GPN = α1 KL + α2 ||Ĝ − G||², L_int the
inverse-frequency weighted cross-entropy, L_traj = ||V − V̂||₂ (λ = 1, 100, 200; α = 1, 1).

Choices where the paper is silent, each a config switch or documented here, in brief; what each was
measured to do, and the switches tried and left off, are in ``docs/loki_model_choices.md`` (the embedded
benchmark, ``small`` preset; N = 1 ADE, vehicles / pedestrians, unless stated):

* **Training traffic** (``data.source.extra_train_traffic_seeds: [2, 3]``; paper: LOKI's 644 scenarios):
  traffic draws 2 and 3 of the four networks join the training split; vehicles on a traffic draw 0.806 x
  the reference, 0.847 x with draw 2 alone (docs/loki_model_choices.md, "Training traffic").
* **Agent frames** (``agent_frame``, :class:`AgentFrame`): history, goal, velocities and edge features
  in each agent's frame; in world coordinates the model stayed behind constant velocity
  (docs/loki_model_choices.md, "Agent frames").
* **Residual on constant velocity** (``residual_velocity``, ``goal_relative_to_cv``, ``cv_k_vehicle`` 3,
  ``cv_k_pedestrian`` 8): corrections to the constant-velocity step and endpoint; vehicles gain 5-7 % at
  N = 1 with k = 3 over k = 1 (docs/loki_model_choices.md, "Residual on constant velocity").
* **Pedestrians' base** (``pedestrian_residual_base: goal_when_moving``, ``goal_base_min_speed`` 0.5 m/s;
  paper: none): from 0.5 m/s a pedestrian steps as a residual on (G − p) / steps left; pedestrians −3.5 %
  on validation, −3.7 % held-out (docs/loki_model_choices.md, "Pedestrians' base").
* **Observed scene before decoding** (``scene_context``, :mod:`loki_exp.models.observed_scene`; paper and
  default ``none``): c' = c + TransformerConv(c, e) on the last observed scene graph; with ``decoder``
  within the seed spread; ``goal`` and ``goal_pedestrians`` (the pedestrians' goals only) did not lower the
  pedestrians' N = 20 in two seeds, and ``goal`` cost the vehicles' N = 1 9 % (docs/loki_model_choices.md,
  "Observed scene before decoding").
* **Units per agent type** (``vehicle_scale`` 1 m, ``pedestrian_scale`` 0.25 m): so that pedestrians'
  errors count in the loss (docs/loki_model_choices.md, "Units per agent type").
* **The N = 1 goal** (``alpha_mode`` 1, beyond the paper's L_GPN): ||D(c, z = 0) − G||² is added to L_GPN,
  so the z = 0 goal is trained as the conditional mean; without it, on validation, 3.261 / 0.503 m
  against 2.547 / 0.458 m; ``pedestrian_alpha_mode`` weighs the pedestrians' term apart (null: the
  same; 0 made their N = 20 3.7 % worse; docs/loki_model_choices.md, "The N = 1 goal").
* **KL weight** (``alpha_kl`` = α1 = 4; paper: 1, in units of G it does not give): 4 is the weight that
  costs no N = 1 figure in either seed (docs/loki_model_choices.md, "KL weight").
* **Goal teacher forcing** (``goal_teacher_forcing``; paper and default 1): the z = 0 goal for half of the
  agents gave a better N = 1, a worse N = 20 (docs/loki_model_choices.md, "Goal teacher forcing").
* **N = 20 goals** (``goal_candidates`` 200, ``sigma_multi`` 1.5, ``pedestrian_sigma_multi`` 2.0; paper:
  20 draws at σ = 1.1): the k-means centres of M draws (:mod:`loki_exp.models.goal_selection`) cover the
  distribution, 20 draws pile up near the mode (docs/loki_model_choices.md, "N = 20 goals").
* **Anchors among the N = 20 goals** (``goal_anchors``; paper: none): the z = 0 goal, the constant-velocity
  endpoint, half its displacement and the last observed position, then N − 4 k-means centres; the first
  two: pedestrians' N = 20 −7.3 % on validation (docs/loki_model_choices.md, "Anchors among the N = 20 goals").
* **Intention dropout** (``intention_dropout`` 0.3 after each hidden layer of both heads; paper: none):
  the heads overfit (docs/loki_model_choices.md, "Intention dropout").
* **Dropout masks** (``dropout_masks``): ``bernoulli``, the default, is torch's dropout bit for bit
  (:class:`~loki_exp.models.layers.BernoulliDropout`); ``uniform`` is faster, another random stream
  (:class:`~loki_exp.models.layers.UniformMaskDropout`; docs/loki_model_choices.md, "Dropout masks").
* **Intention weights** (``intent_weight_power`` 0.5; paper: inverse frequencies, 1): vehicles 63 % frame
  accuracy with the paper's, 72 % with their square root (docs/loki_model_choices.md, "Intention weights").
* **Persistence prior** (``intention_persistence``, the gain g, 4): logits += W · one-hot(last observed
  action), W = g · I at init: the head learns the changes (docs/loki_model_choices.md, "Persistence prior").
* **Road nodes**: one learned 80-d feature for all (``road_node_embedding``): their only information,
  where they are, reaches the receiving agent through Δp, so the model stays translation invariant.
  Agents and road nodes share one softmax per receiving agent; road outputs are discarded.
* **Intention conditioning ι (13-d)**: the agent's own-type class probabilities, with the other
  type's part a one-hot ``None`` (the layout of the 13 observed-action inputs): 80 + 8 + 5 = 93.
* **Intention timing**: step k predicts ``fut_intent[:, k]`` (the action q frames after future frame
  k) and conditions the velocity to future frame k on it; the paper's "intent at m conditions
  m + 1" would need the intent at the last observed frame, which is not a future label.
* **GRU input** (``goal_in_decoder_input``, ``intention_in_state``): the predicted velocity, the new
  position and, a documented deviation, what remains to the goal, G − p; and the intention ι^k, so
  that neighbours read it through the next step's message passing (the paper shares intentions by
  message passing). With the goal only in h⁰ (the paper's table) the decoder learnt to ignore it:
  N = 1 improved (2.98 m on vehicles) but N = 20 collapsed onto it (2.93 m minADE against 2.51 m).
* **Graph per step** (``graph_per_step``): the radius graph is rebuilt at every future step from the
  predicted positions, vectorised over the batch (all same-scene pairs as candidates, kept within
  ``agent_radius`` / ``road_radius``); ``false`` keeps the last observed frame's edges.
* **Untrained classes**: ``None`` and ``Cut in`` are never trained (weight 0, no loss on cut-in
  samples); their logits are fixed at
  :data:`~loki_exp.models.scene_graph_decoder.UNTRAINED_LOGIT`, so they are never predicted nor
  fed to the trajectory head. Each agent runs only its own type's intention head.
* **SG off**: the same TransformerConv runs with no edges, so each node keeps only its root term
  W1 h_i (an agent sees neither other agents nor road nodes; same parameters otherwise).
* **IC off** (the paper's "Ours"): observed actions are zeroed out of the encoder input (lane flags
  stay: they are environment labels), the intention heads are not run, and the trajectory head sees
  zeros in its 13 intention inputs (same 93-wide head, so ablations differ only in the signal).
* **Context agents** (present at the last observed frame, no complete future) are decoded as graph
  nodes; in training those without a ground-truth endpoint follow the CVAE's z = 0 goal.
* **Intention loss**: per agent type, weighted mean cross-entropy (``torch.nn.functional.cross_entropy``
  with class weights), vehicle and pedestrian terms summed; labels ``IGNORE_INTENT`` and ``None`` and
  agents without ``has_loss`` are ignored.
* **Oracle intentions** (annotation-frequency study): ground-truth intentions, available every
  ``round(native_hz / oracle_intention_hz)`` future steps from step 0 and held in between, replace the
  predicted ι in training and test; where the held label is unknown the prediction is used.
* **Persistence bias** (``vehicle_persistence_bias`` 12, ``pedestrian_persistence_bias`` 16; class default 0;
  paper: none): outside training, b on the last observed action's logit, reported intentions only
  (``persistence_bias_in_decoder: false``); the main job's vehicles on validation 82.0 / 66.1 % against
  77.8 / 61.0 % at b = 0, accuracy / balanced accuracy (docs/loki_model_choices.md, "Persistence bias").

Diagnoses (docs/loki_model_choices.md): a pedestrian's departure from constant velocity is hardly
predictable from its own track ("Why pedestrians' N = 20 stays near 0.55x constant velocity"); the
vehicles' N = 1 error is progress, not direction, and the model learnt the training scenarios' traffic
("Why vehicles' N = 1 stayed near 0.9x constant velocity off validation"); the intention heads learnt to
read the teacher-forced goal ("Why the vehicle intentions trail persistence"), and with the default
biases the reported intentions are persistence but for few frames ("Where the intention heads stand").

Tried and left off (docs/loki_model_choices.md, "Switches measured against the recipe without
intention dropout and left off" and "Measured with intention dropout 0.3, left off"):

* losses and targets: ``position_weight`` 0.25 (also at the KL weight 4), ``mode_distance: euclidean``,
  ``intent_weight_power`` 0, ``intention_goal: mode``, ``goal_teacher_forcing`` 0.5 (all or vehicles);
* model: ``residual_base: goal``, ``pedestrian_residual_base: goal``, ``goal_dropout`` 0.2, agent-agent
  edges to 40 m, ``traffic_light_input`` (every agent or vehicles only);
* data: ``data.mirror``, half the training windows, more training scenarios on other networks
  (``data.source.extra_train_seeds``), twice the scenarios (``data.source.preset=medium``);
* training and test time: an exponential moving average of the weights, other single goals than z = 0.
"""

from __future__ import annotations

import logging
from typing import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from loki_exp.data import schema
from loki_exp.data.batch import Forecast, SceneBatch, SceneSample
from loki_exp.models.agent_frame import AgentFrame, type_units
from loki_exp.models.base import ForecastModel
from loki_exp.models.cv import ConstantVelocity
from loki_exp.models.goal_cvae import GoalCVAE
from loki_exp.models.goal_selection import kmeans_goals
from loki_exp.models.observed_scene import ObservedSceneContext
from loki_exp.models.scene_graph_decoder import NUM_INTENT_INPUTS, DecoderOutput, SceneGraphDecoder

log = logging.getLogger(__name__)

NUM_LANE_FLAGS = len(schema.LANE_COLUMNS)  # 6
ENCODER_INPUTS = 2 + NUM_INTENT_INPUTS + NUM_LANE_FLAGS  # 21
NUM_SIGNAL_FLAGS = len(schema.SIGNAL_COLUMNS)  # 5, with traffic_light_input (beyond the paper)


#: The anchors on the constant-velocity path: the share of its displacement their endpoint lies at.
ANCHORS_ALONG_CONSTANT_VELOCITY = {"constant_velocity": 1.0, "half_constant_velocity": 0.5, "stay": 0.0}
#: Fixed goals that ``goal_anchors`` can put among the N > 1 goals (:meth:`LokiModel.anchor_goals`).
GOAL_ANCHORS = ("mode", *ANCHORS_ALONG_CONSTANT_VELOCITY)
#: Who reads the observed scene (beyond the paper): nobody (the paper), the decoder's h0, also the goal
#: network, or the goal network of pedestrians only (vehicles' goals as the paper's).
SCENE_CONTEXTS = ("none", "decoder", "goal", "goal_pedestrians")


def oracle_intentions(fut_intent: Tensor, agent_type: Tensor, stride: int) -> Tensor:
    """Ground-truth intention labels seen at one in ``stride`` future steps, held in between.

    ``fut_intent`` [A, T]; returns [A, T] labels with :data:`IGNORE_INTENT` where the held label is
    unknown or the ``None`` class of the agent's type (the model's own prediction is used there).
    """
    steps = torch.arange(fut_intent.shape[1], device=fut_intent.device)
    held = fut_intent[:, (steps // stride) * stride]
    none = torch.where(agent_type == schema.VEHICLE, schema.VEHICLE_NONE, schema.PEDESTRIAN_NONE)
    return torch.where(held == none[:, None], torch.full_like(held, schema.IGNORE_INTENT), held)


def inverse_frequency_weights(counts: np.ndarray, ignored: Sequence[int], power: float = 1.0) -> np.ndarray:
    """w_c = (n / (C · n_c))^power over the C classes seen (n their total); 0 for unseen and ignored.

    ``power`` = 1 is the paper's inverse frequency; < 1 tempers it (see ``intent_weight_power``).
    """
    counts = counts.astype(np.float64).copy()
    counts[list(ignored)] = 0
    seen = counts > 0
    weights = np.zeros_like(counts)
    weights[seen] = (counts[seen].sum() / (seen.sum() * counts[seen])) ** power
    return weights


class LokiModel(ForecastModel):
    """LOKI: observation encoder, goal proposal CVAE, recurrent scene graph + intention/trajectory decoder."""

    def __init__(
        self,
        use_intention: bool = True,
        use_scene_graph: bool = True,
        oracle_intention_hz: float | None = None,
        encoder_hidden: int = 64,
        goal_destination_sizes: Sequence[int] = (2, 8, 16, 16),
        goal_latent_sizes: Sequence[int] = (80, 8, 50, 32),
        goal_decoder_sizes: Sequence[int] = (80, 1024, 512, 1024, 2),
        edge_attr_sizes: Sequence[int] = (8, 16, 16),
        vehicle_intention_sizes: Sequence[int] = (80, 256, 128, 8),
        pedestrian_intention_sizes: Sequence[int] = (80, 256, 128, 5),
        trajectory_sizes: Sequence[int] = (93, 80, 40, 2),
        lambda_gpn: float = 1.0,
        lambda_intent: float = 100.0,
        lambda_traj: float = 200.0,
        alpha_kl: float = 1.0,
        alpha_goal: float = 1.0,
        alpha_mode: float = 1.0,
        pedestrian_alpha_mode: float | None = None,
        mode_distance: str = "squared",
        position_weight: float = 0.0,
        goal_teacher_forcing: float = 1.0,
        pedestrian_goal_teacher_forcing: float | None = None,
        intention_goal: str = "decoder",
        sigma_single: float = 0.0,
        sigma_multi: float = 1.5,
        pedestrian_sigma_multi: float | None = None,
        goal_candidates: int | None = 200,
        goal_anchors: Sequence[str] = (),
        vehicle_scale: float = 1.0,
        pedestrian_scale: float = 0.25,
        agent_frame: bool = True,
        frame_min_speed: float = 1.0,
        residual_velocity: bool = True,
        residual_base: str = "cv",
        pedestrian_residual_base: str | None = None,
        goal_base_min_speed: float = 0.5,
        goal_relative_to_cv: bool = True,
        cv_k_vehicle: int = 1,
        cv_k_pedestrian: int = 5,
        graph_per_step: bool = True,
        goal_in_decoder_input: bool = True,
        intention_in_state: bool = True,
        intention_persistence: float = 4.0,
        vehicle_persistence_bias: float = 0.0,
        pedestrian_persistence_bias: float = 0.0,
        persistence_bias_in_decoder: bool = False,
        intent_weight_power: float = 0.5,
        intention_dropout: float = 0.0,  # the table's stack (and older checkpoints' layout); the config sets 0.3
        goal_dropout: float = 0.0,
        dropout_masks: str = "bernoulli",
        agent_radius: float = 20.0,
        road_radius: float = 35.0,
        scene_context: str = "none",
        traffic_light_input: bool | str = False,
    ) -> None:
        super().__init__()
        if oracle_intention_hz is not None and (not use_intention or oracle_intention_hz <= 0):
            raise ValueError(
                f"oracle_intention_hz={oracle_intention_hz} needs use_intention=true and a positive rate"
            )
        self.oracle_intention_hz = oracle_intention_hz
        self.lambda_gpn, self.lambda_intent, self.lambda_traj = lambda_gpn, lambda_intent, lambda_traj
        self.alpha_kl, self.alpha_goal, self.alpha_mode = alpha_kl, alpha_goal, alpha_mode
        self.pedestrian_alpha_mode = pedestrian_alpha_mode
        if mode_distance not in ("squared", "euclidean"):
            raise ValueError(f"mode_distance={mode_distance!r}; expected 'squared' or 'euclidean'")
        self.mode_distance, self.position_weight = mode_distance, position_weight
        self.goal_teacher_forcing = goal_teacher_forcing
        self.pedestrian_goal_teacher_forcing = pedestrian_goal_teacher_forcing
        if intention_goal not in ("decoder", "mode"):
            raise ValueError(f"intention_goal={intention_goal!r}; expected 'decoder' or 'mode'")
        self.intention_goal = intention_goal
        self.sigma_single, self.sigma_multi = sigma_single, sigma_multi
        self.pedestrian_sigma_multi = pedestrian_sigma_multi
        if goal_candidates is not None and goal_candidates < 1:
            raise ValueError(f"goal_candidates={goal_candidates}; expected null or a positive count")
        self.goal_candidates = goal_candidates
        unknown = sorted(set(goal_anchors) - set(GOAL_ANCHORS))
        if unknown or len(set(goal_anchors)) != len(goal_anchors):
            raise ValueError(f"goal_anchors={list(goal_anchors)}; expected distinct names among {list(GOAL_ANCHORS)}")
        self.goal_anchors = tuple(goal_anchors)
        self.vehicle_scale, self.pedestrian_scale = vehicle_scale, pedestrian_scale
        self.agent_frame, self.frame_min_speed = agent_frame, frame_min_speed
        self.goal_relative_to_cv = goal_relative_to_cv
        self.intent_weight_power = intent_weight_power
        self.constant_velocity = ConstantVelocity(cv_k_vehicle, cv_k_pedestrian)

        # Observation encoder: GRU(21 -> 64); beyond the paper, + 5 signal flags (traffic_light_input):
        # read by every agent (true) or by vehicles only (``vehicles``: pedestrians read "unknown").
        if traffic_light_input not in (False, True, "vehicles"):
            raise ValueError(f"traffic_light_input={traffic_light_input!r}; expected false, true or 'vehicles'")
        self.traffic_light_input = traffic_light_input
        self.encoder_past = nn.GRUCell(ENCODER_INPUTS + bool(traffic_light_input) * NUM_SIGNAL_FLAGS, encoder_hidden)
        # Beyond the paper: the encoding reads the observed scene, for the decoder's h0 (decoder), for
        # the goal network as well (goal), or for the pedestrians' goal network only (goal_pedestrians).
        if scene_context not in SCENE_CONTEXTS:
            raise ValueError(f"scene_context={scene_context!r}; expected one of {', '.join(SCENE_CONTEXTS)}")
        self.scene_context = scene_context
        self.observed_scene = ObservedSceneContext(encoder_hidden, edge_attr_sizes) if scene_context != "none" else None
        # Long-term goal proposal network (PECNet CVAE), conditioned on the 64-d history encoding.
        self.goal_proposal = GoalCVAE(goal_destination_sizes, goal_latent_sizes, goal_decoder_sizes, goal_dropout,
                                      dropout_masks)
        state = encoder_hidden + self.goal_proposal.destination_dim  # 64 + 16 = 80
        self._check_widths(
            state, edge_attr_sizes, vehicle_intention_sizes, pedestrian_intention_sizes, trajectory_sizes
        )
        # Scene graph + prediction module.
        self.decoder = SceneGraphDecoder(
            state, edge_attr_sizes, vehicle_intention_sizes, pedestrian_intention_sizes, trajectory_sizes,
            use_intention=use_intention, use_scene_graph=use_scene_graph, graph_per_step=graph_per_step,
            goal_in_decoder_input=goal_in_decoder_input, intention_in_state=intention_in_state,
            residual_velocity=residual_velocity, residual_base=residual_base, intention_persistence=intention_persistence,
            intention_dropout=intention_dropout, dropout_masks=dropout_masks, agent_radius=agent_radius,
            road_radius=road_radius, vehicle_persistence_bias=vehicle_persistence_bias,
            pedestrian_persistence_bias=pedestrian_persistence_bias, persistence_bias_in_decoder=persistence_bias_in_decoder,
            pedestrian_residual_base=pedestrian_residual_base, goal_base_min_speed=goal_base_min_speed,
        )

        # Inverse-frequency class weights (fit_data_statistics); uniform over real classes until fitted.
        self.register_buffer(
            "vehicle_intent_weight", self._uniform_weights(schema.NUM_VEHICLE_INTENTS, schema.VEHICLE_NONE)
        )
        self.register_buffer(
            "pedestrian_intent_weight", self._uniform_weights(schema.NUM_PEDESTRIAN_INTENTS, schema.PEDESTRIAN_NONE)
        )

    # The ablation switches live on the decoder; the model exposes them (tests and configs flip them).
    @property
    def use_intention(self) -> bool:
        return self.decoder.use_intention

    @use_intention.setter
    def use_intention(self, value: bool) -> None:
        self.decoder.use_intention = value

    @property
    def use_scene_graph(self) -> bool:
        return self.decoder.use_scene_graph

    @use_scene_graph.setter
    def use_scene_graph(self, value: bool) -> None:
        self.decoder.use_scene_graph = value

    # ------------------------------------------------------------------------------ construction
    @staticmethod
    def _check_widths(
        state: int, edge: Sequence[int], veh: Sequence[int], ped: Sequence[int], traj: Sequence[int]
    ) -> None:
        expected = {
            "edge_attr_sizes[0]": (edge[0], 8),
            "vehicle_intention_sizes": ((veh[0], veh[-1]), (state, schema.NUM_VEHICLE_INTENTS)),
            "pedestrian_intention_sizes": ((ped[0], ped[-1]), (state, schema.NUM_PEDESTRIAN_INTENTS)),
            "trajectory_sizes": ((traj[0], traj[-1]), (state + NUM_INTENT_INPUTS, 2)),
        }
        for name, (got, want) in expected.items():
            if tuple(np.atleast_1d(got)) != tuple(np.atleast_1d(want)):
                raise ValueError(f"LokiModel: {name} gives (in, out) {got}, the decoder state of {state} needs {want}")

    @staticmethod
    def _uniform_weights(num_classes: int, none_class: int) -> Tensor:
        weights = torch.ones(num_classes)
        weights[none_class] = 0.0
        return weights

    def fit_data_statistics(self, samples: Sequence[SceneSample]) -> None:
        """Inverse class frequencies of the training intentions (``has_loss`` agents, known labels)."""
        for agent_type, num, none, buffer in (
            (schema.VEHICLE, schema.NUM_VEHICLE_INTENTS, schema.VEHICLE_NONE, self.vehicle_intent_weight),
            (schema.PEDESTRIAN, schema.NUM_PEDESTRIAN_INTENTS, schema.PEDESTRIAN_NONE, self.pedestrian_intent_weight),
        ):
            counts = np.zeros(num, dtype=np.int64)
            for s in samples:
                labels = s.fut_intent[s.has_loss & (s.agent_type == agent_type)].ravel()
                labels = labels[labels != schema.IGNORE_INTENT]
                if labels.size and (labels.min() < 0 or labels.max() >= num):
                    raise ValueError(
                        f"{s.scenario}@{s.anchor_frame}: intention labels outside [0, {num}): {np.unique(labels)}"
                    )
                counts += np.bincount(labels, minlength=num)
            weights = inverse_frequency_weights(counts, [none], self.intent_weight_power)
            buffer.copy_(torch.as_tensor(weights, dtype=buffer.dtype))
            log.info("LOKI intention weights (%s): counts %s -> weights %s", schema.AGENT_TYPES[agent_type],
                     counts.tolist(), [round(w, 3) for w in buffer.tolist()])

    # ------------------------------------------------------------------------- frames / encoder
    def frames(self, batch: SceneBatch) -> tuple[AgentFrame, Tensor]:
        """Each agent's frame and its constant-velocity displacement per frame in it (model units)."""
        velocity = self.constant_velocity.velocity(batch)  # [A, 2] world m/s
        scale = type_units(batch.agent_type, self.vehicle_scale, self.pedestrian_scale, velocity.dtype)
        if self.agent_frame:
            frame = AgentFrame.from_motion(batch.last_obs_pos, velocity, batch.last_heading, self.frame_min_speed, scale)
        else:
            ones = torch.ones_like(scale)
            frame = AgentFrame(batch.last_obs_pos, ones, torch.zeros_like(ones), scale)
        cv_step = frame.to_local(velocity * batch.dt)
        return frame, cv_step

    def encode_observation(self, batch: SceneBatch, frame: AgentFrame | None = None) -> Tensor:
        """c_i = GRU over [relative position, action one-hots, lane flags (, signal flags)]; absent
        frames are skipped."""
        frame = frame if frame is not None else self.frames(batch)[0]
        relative = frame.to_local(batch.obs_pos - batch.last_obs_pos[:, None])
        actions = torch.cat(
            [
                F.one_hot(batch.obs_vehicle_action, schema.NUM_VEHICLE_INTENTS),
                F.one_hot(batch.obs_pedestrian_action, schema.NUM_PEDESTRIAN_INTENTS),
            ],
            dim=-1,
        ).to(relative.dtype)
        if not self.use_intention:
            actions = torch.zeros_like(actions)
        observed = [relative, actions, batch.obs_lane.to(relative.dtype)]
        if self.traffic_light_input:
            signal = batch.obs_signal.to(relative.dtype)
            if self.traffic_light_input == "vehicles":
                unknown = signal.new_tensor(schema.SIGNAL_UNKNOWN)
                signal = torch.where((batch.agent_type == schema.VEHICLE)[:, None, None], signal, unknown)
            observed.append(signal)
        inputs = torch.cat(observed, dim=-1)
        h = relative.new_zeros(batch.num_agents, self.encoder_past.hidden_size)
        for t in range(batch.t_obs):
            h = torch.where(batch.obs_valid[:, t, None], self.encoder_past(inputs[:, t], h), h)
        return h

    def encode(self, batch: SceneBatch, frame: AgentFrame, cv_step: Tensor) -> tuple[Tensor, Tensor]:
        """(the goal network's condition, the decoder's c in h⁰) [A, 64] each: c_i for both (the paper),
        or c_i after reading the last observed scene (:class:`ObservedSceneContext`, ``scene_context``)."""
        c = self.encode_observation(batch, frame)
        if self.observed_scene is None:
            return c, c
        scene = self.observed_scene(batch, c, frame.to_world(cv_step), frame, self.use_scene_graph)
        if self.scene_context == "goal":
            return scene, scene
        if self.scene_context == "goal_pedestrians":
            return torch.where((batch.agent_type == schema.PEDESTRIAN)[:, None], scene, c), scene
        return c, scene

    def ground_truth_goal(self, batch: SceneBatch, frame: AgentFrame | None = None,
                          cv_step: Tensor | None = None) -> Tensor:
        """The CVAE's target: the endpoint in the agent's frame, model units, minus the
        constant-velocity endpoint when ``goal_relative_to_cv`` [A, 2]."""
        if frame is None or cv_step is None:
            frame, cv_step = self.frames(batch)
        goal = frame.to_local(batch.fut_pos[:, -1] - batch.last_obs_pos)
        return goal - self._cv_goal(cv_step, batch.t_fut)

    def goal_endpoints(self, batch: SceneBatch, goals: Tensor, frame: AgentFrame, cv_step: Tensor) -> Tensor:
        """Where K goals [K, A, 2] (the CVAE's units) put each agent's endpoint: [K, A, 2] world metres
        (:meth:`ground_truth_goal` inverted; for diagnoses that compare a decode with its goal)."""
        k = goals.shape[0]
        local = (goals + self._cv_goal(cv_step, batch.t_fut)[None]).flatten(0, 1)
        return batch.last_obs_pos[None] + frame.repeat(k).to_world(local).reshape(goals.shape)

    def _cv_goal(self, cv_step: Tensor, t_fut: int) -> Tensor:
        return cv_step * t_fut if self.goal_relative_to_cv else torch.zeros_like(cv_step)

    def truncation_sigma(self, num_samples: int, agent_type: Tensor | None = None) -> float | Tensor:
        """The truncation trick: N(0, 0) for a single shot, N(0, sigma_multi²) for multimodal sampling;
        with ``agent_type`` [A] and a ``pedestrian_sigma_multi``, one σ per agent [A]."""
        if num_samples == 1:
            return self.sigma_single
        if agent_type is None or self.pedestrian_sigma_multi is None:
            return self.sigma_multi
        return torch.where(agent_type == schema.PEDESTRIAN, self.pedestrian_sigma_multi, self.sigma_multi).float()

    def _oracle_labels(self, batch: SceneBatch) -> Tensor | None:
        if self.oracle_intention_hz is None:
            return None
        native_hz = 1.0 / batch.dt
        stride = int(round(native_hz / self.oracle_intention_hz))
        if stride < 1:
            raise ValueError(f"oracle_intention_hz={self.oracle_intention_hz} exceeds the data rate {native_hz:g} Hz")
        return oracle_intentions(batch.fut_intent, batch.agent_type, stride)

    def decode_goals(
        self, batch: SceneBatch, context: Tensor, goals: Tensor, frame: AgentFrame, cv_step: Tensor
    ) -> DecoderOutput:
        """Decode K goals per agent ([K, A, 2], the CVAE's units) at once: h⁰ = [c, E_d(G)], K graph copies."""
        k, a = goals.shape[0], batch.num_agents
        h0 = torch.cat([context.expand(k, -1, -1), self.goal_proposal.encode_destination(goals)], dim=-1)
        goals = goals + self._cv_goal(cv_step, batch.t_fut)
        return self.decoder(batch, h0.reshape(k * a, -1), goals.reshape(k * a, 2), cv_step.repeat(k, 1),
                            frame.repeat(k), k, self._oracle_labels(batch))

    # ---------------------------------------------------------------------------------- interface
    def loss(self, batch: SceneBatch) -> dict[str, Tensor]:
        """λ1 (α1 KL + α2 ||Ĝ - G||²) + λ2 L_int + λ3 ||V - V̂||₂, on ``has_loss`` agents' valid futures."""
        frame, cv_step = self.frames(batch)
        context, decoder_context = self.encode(batch, frame, cv_step)
        goal = self.ground_truth_goal(batch, frame, cv_step)
        has_goal = batch.fut_valid[:, -1]
        cvae = self.goal_proposal(context, goal)
        gpn_mask = batch.has_loss & has_goal
        gpn_kl = _masked_mean(GoalCVAE.kl_divergence(cvae.mu, cvae.logvar), gpn_mask)
        gpn_goal = _masked_mean((cvae.goal - goal).pow(2).sum(-1), gpn_mask)

        # The z = 0 goal, the N = 1 forecast's, trained towards G with weight alpha_mode.
        mode_goal = self.goal_proposal.sample(context, 1, sigma=0.0)[0]
        mode_error = (mode_goal - goal).pow(2).sum(-1)
        if self.mode_distance == "euclidean":  # minimised by the geometric median: the FDE-optimal single goal
            mode_error = (mode_error + 1e-9).sqrt()
        gpn_mode = _masked_mean(mode_error, gpn_mask)
        if self.pedestrian_alpha_mode is None:
            mode_term = self.alpha_mode * gpn_mode
        else:  # the pedestrians' own weight (docs/loki_model_choices.md, "The N = 1 goal")
            weight = torch.where(batch.agent_type == schema.PEDESTRIAN, self.pedestrian_alpha_mode, self.alpha_mode)
            mode_term = _masked_mean(weight * mode_error, gpn_mask)

        # Training conditions on the ground-truth goal (the paper), for a random fraction
        # ``goal_teacher_forcing`` of the agents; the others, and agents without a ground-truth
        # endpoint, follow the CVAE's z = 0 goal, the one they will follow at N = 1.
        forced = has_goal
        rate = torch.full(has_goal.shape, self.goal_teacher_forcing, device=goal.device)
        if self.pedestrian_goal_teacher_forcing is not None:
            rate = torch.where(batch.agent_type == schema.PEDESTRIAN, self.pedestrian_goal_teacher_forcing, rate)
        if (rate < 1.0).any():
            forced = forced & (torch.rand(has_goal.shape, device=goal.device) < rate)
        decoder_goal = torch.where(forced[:, None], goal, mode_goal.detach())
        if self.intention_goal == "mode" and self.use_intention:
            # A second graph copy decodes every agent from its z = 0 goal, the N = 1 forecast's; the
            # intention heads are trained there, the trajectory on the first copy.
            both = self.decode_goals(batch, decoder_context, torch.stack([decoder_goal, mode_goal.detach()]), frame,
                                     cv_step)
            out, out_intent = both.copy(0, batch.num_agents), both.copy(1, batch.num_agents)
        else:
            out = out_intent = self.decode_goals(batch, decoder_context, decoder_goal[None], frame, cv_step)

        path = torch.cat([batch.last_obs_pos[:, None], batch.fut_pos], dim=1)
        true_vel = frame.to_local(path[:, 1:] - path[:, :-1])
        prev_valid = torch.cat([torch.ones_like(batch.fut_valid[:, :1]), batch.fut_valid[:, :-1]], dim=1)
        vel_mask = batch.has_loss[:, None] & batch.fut_valid & prev_valid
        traj = _masked_mean((out.velocity - true_vel).norm(dim=-1), vel_mask)
        # Beyond the paper: the positions those velocities add up to (per-step velocity errors drift).
        true_offset = frame.to_local(batch.fut_pos - batch.last_obs_pos[:, None])
        pos_mask = batch.has_loss[:, None] & batch.fut_valid
        traj_pos = _masked_mean((out.velocity.cumsum(dim=1) - true_offset).norm(dim=-1), pos_mask)

        intent = self.intention_loss(batch, out_intent) if self.use_intention else traj.new_zeros(())
        gpn = self.alpha_kl * gpn_kl + self.alpha_goal * gpn_goal + mode_term
        total = (self.lambda_gpn * gpn + self.lambda_intent * intent
                 + self.lambda_traj * (traj + self.position_weight * traj_pos))
        return {"gpn_kl": gpn_kl, "gpn_goal": gpn_goal, "gpn_mode": gpn_mode, "intent": intent, "traj": traj,
                "traj_pos": traj_pos, "total": total}

    def intention_loss(self, batch: SceneBatch, out: DecoderOutput) -> Tensor:
        """Σ over agent types of the inverse-frequency weighted mean cross-entropy over (agent, step)."""
        total = out.velocity.new_zeros(())
        for agent_type, logits, weight in (
            (schema.VEHICLE, out.vehicle_logits, self.vehicle_intent_weight),
            (schema.PEDESTRIAN, out.pedestrian_logits, self.pedestrian_intent_weight),
        ):
            rows = batch.has_loss & (batch.agent_type == agent_type)
            labels = batch.fut_intent[rows]  # in range: SceneBatch checks its labels when it is made
            known = labels != schema.IGNORE_INTENT
            if not (known & (weight[labels.clamp(min=0)] > 0)).any():
                continue  # no labelled step of this type in the batch (weighted mean undefined)
            total = total + F.cross_entropy(
                logits[rows].flatten(0, 1), labels.flatten(), weight=weight, ignore_index=schema.IGNORE_INTENT
            )
        return total

    def sample_goals(self, batch: SceneBatch, context: Tensor, num_samples: int, cv_step: Tensor) -> Tensor:
        """K goals per agent [K, A, 2] (the CVAE's units): K draws with the truncation σ (the paper),
        or, with ``goal_candidates`` M > K, the K k-means centres of M draws (they cover the
        distribution instead of piling up near its mode). For K > 1 the F ``goal_anchors`` come
        first and the draws or centres fill the other K − F."""
        sigma = self.truncation_sigma(num_samples, batch.agent_type)
        if num_samples == 1:
            return self.goal_proposal.sample(context, 1, sigma)
        # N < F: the first N anchors
        anchors = self.anchor_goals(context, cv_step, batch.t_fut, self.goal_anchors[:num_samples])
        free = num_samples - len(anchors)
        if free == 0:
            return anchors
        if self.goal_candidates is None or self.goal_candidates <= free:
            chosen = self.goal_proposal.sample(context, free, sigma)
        else:
            chosen = kmeans_goals(self.goal_proposal.sample(context, self.goal_candidates, sigma), free)
        return torch.cat([anchors, chosen])

    def anchor_goals(self, context: Tensor, cv_step: Tensor, t_fut: int, names: Sequence[str]) -> Tensor:
        """[F, A, 2] the anchors ``names`` in the CVAE's units: ``mode`` the z = 0 goal (the N = 1
        forecast's), ``constant_velocity`` the constant-velocity endpoint, ``half_constant_velocity``
        half its displacement (an agent that slows down or stops on the way), ``stay`` the last
        observed position (one that does not move on)."""
        if not names:
            return context.new_zeros(0, context.shape[0], 2)
        cv_goal = self._cv_goal(cv_step, t_fut)
        return torch.stack([self.goal_proposal.sample(context, 1, sigma=0.0)[0] if name == "mode"
                            else ANCHORS_ALONG_CONSTANT_VELOCITY[name] * cv_step * t_fut - cv_goal
                            for name in names])

    @torch.no_grad()
    def predict(self, batch: SceneBatch, num_samples: int) -> Forecast:
        """K futures in world metres; goals z ~ N(0, σ²) with the truncation σ (z = 0 for N = 1)."""
        frame, cv_step = self.frames(batch)
        context, decoder_context = self.encode(batch, frame, cv_step)
        goals = self.sample_goals(batch, context, num_samples, cv_step)  # [K, A, 2]
        return self.forecast_goals(batch, decoder_context, goals, frame, cv_step)

    def forecast_goals(self, batch: SceneBatch, decoder_context: Tensor, goals: Tensor, frame: AgentFrame,
                       cv_step: Tensor) -> Forecast:
        """The futures [K, A, T, 2] (world metres) and intentions decoded from K given goals [K, A, 2]
        (the CVAE's units): ``predict``'s, and any other goals a diagnosis decodes (the ground truth's)."""
        k, a = goals.shape[:2]
        out = self.decode_goals(batch, decoder_context, goals, frame, cv_step)
        offsets = frame.repeat(k).to_world(out.velocity.cumsum(dim=1)).reshape(k, a, batch.t_fut, 2)
        unstack = lambda x: x.reshape(k, a, batch.t_fut, -1) if x is not None else None
        return Forecast(
            traj=batch.last_obs_pos[None, :, None] + offsets,
            vehicle_intent_logits=unstack(out.vehicle_logits),
            pedestrian_intent_logits=unstack(out.pedestrian_logits),
        )


def _masked_mean(values: Tensor, mask: Tensor) -> Tensor:
    """Mean of ``values`` where ``mask``; 0 (with a gradient path) when nothing is selected."""
    mask = mask.to(values.dtype)
    return (values * mask).sum() / mask.sum().clamp(min=1.0)
