# LOKI (Girase et al., ICCV 2021): paper §4 and supplement §B/§C. Layer widths quote the
# supplement's tables (input width first); see loki_exp.models.loki for the choices made where the
# paper is silent.
_target_: loki_exp.models.loki.LokiModel
use_intention: true  # IC: observed actions in, intention heads and intention conditioning
use_scene_graph: true  # SG: message passing over agents and road entrance/exit nodes
oracle_intention_hz: null  # annotation-frequency study: 5, 2.5, 1.67, 1.25 or 1 (ground-truth intentions)
encoder_hidden: 64  # encoder_past.GRUCell.enc [15, 21] -> [64]
goal_destination_sizes: [2, 8, 16, 16]  # encoder_destination
goal_latent_sizes: [80, 8, 50, 32]  # encoder_latent -> [mu, logvar] (16 + 16)
goal_decoder_sizes: [80, 1024, 512, 1024, 2]  # decoder_latent
edge_attr_sizes: [8, 16, 16]  # edge_attr
vehicle_intention_sizes: [80, 256, 128, 8]  # vehicle_intention_predictor
pedestrian_intention_sizes: [80, 256, 128, 5]  # pedestrian_intention_predictor
trajectory_sizes: [93, 80, 40, 2]  # trajectory_predictor
lambda_gpn: 1.0  # supplement §C.1: lambda_1
lambda_intent: 100.0  # lambda_2
lambda_traj: 200.0  # lambda_3
alpha_kl: 4.0  # alpha_1; the paper's 1 in units it does not give; 4 chosen on validation over 1, 8, 16 (docs/loki_model_choices.md, "KL weight")
alpha_goal: 1.0  # alpha_2
alpha_mode: 1.0  # beyond the paper: ||D(c, z=0) - G||^2, so the N = 1 goal is the conditional mean
pedestrian_alpha_mode: null  # the pedestrians' own weight of that term (null: alpha_mode; 0 measured worse for their N = 20, docs/loki_model_choices.md, "The N = 1 goal")
mode_distance: squared  # of that term: squared (the conditional mean) | euclidean (the geometric median, FDE-optimal)
position_weight: 0.0  # beyond the paper: L_traj += w * mean ||P - P_hat|| over the future positions
intention_goal: decoder  # intention loss on the trajectory's decode (decoder: the paper) or on a second copy decoded from the z = 0 goal (mode)
goal_teacher_forcing: 1.0  # fraction of agents decoded from the ground-truth goal in training (paper: all)
pedestrian_goal_teacher_forcing: null  # pedestrians' own fraction (null: goal_teacher_forcing)
sigma_single: 0.0  # truncation trick: z ~ N(0, 0) for N = 1
sigma_multi: 1.5  # z ~ N(0, 1.5²) for N > 1, chosen on validation with goal_candidates (docs/loki_model_choices.md, "N = 20 goals"); the paper's 1.1
goal_candidates: 200  # N > 1: the N k-means centres of M = 200 draws (goal_selection; docs/loki_model_choices.md, "N = 20 goals"); null = N draws (the paper)
goal_anchors: [mode, constant_velocity, half_constant_velocity, stay]  # N > 1: the first goals of the N, the rest k-means centres (mode: the z = 0 goal, so the N = 1 forecast is among them; constant_velocity: its endpoint; half_constant_velocity: half its displacement; stay: the last observed position); chosen on validation and a traffic draw, docs/loki_model_choices.md, "Anchors among the N = 20 goals"; [] = every goal from the candidates
pedestrian_sigma_multi: 2.0  # pedestrians' sigma for N > 1 (null: sigma_multi); 2.0 chosen on validation over 1.5 and 2.5 at alpha_kl 4 (docs/loki_model_choices.md, "KL weight")
vehicle_scale: 1.0  # metres per model unit for vehicles (inputs, goals, velocities, edge features)
pedestrian_scale: 0.25  # and for pedestrians (their steps are ~8x shorter)
# Choices where the paper is silent (docs/loki_model_choices.md gives the measured effect of each):
agent_frame: true  # inputs, goals and velocities in each agent's frame (x along its heading)
frame_min_speed: 1.0  # m/s: slower agents take their box heading instead of their motion
residual_velocity: true  # the trajectory head predicts a correction to the constant-velocity step
residual_base: cv  # that step: cv (constant velocity) | goal ((G - p) / steps left: straight for the goal)
pedestrian_residual_base: goal_when_moving  # the pedestrians' own base: goal at >= goal_base_min_speed, else cv (null: residual_base; chosen on validation and the held-out simulation over cv and goal, four seeds, docs/loki_model_choices.md, "Pedestrians' base")
goal_base_min_speed: 0.5  # m/s, constant-velocity speed from which goal_when_moving heads for the goal
goal_relative_to_cv: true  # the CVAE models the endpoint minus the constant-velocity endpoint
cv_k_vehicle: 3  # constant-velocity base inside the model: velocities averaged (vehicles: 3 chosen on validation over 1, two seeds)
cv_k_pedestrian: 8  # (pedestrians: 8 chosen on validation over the reference's 5, three seeds; docs/loki_model_choices.md, "Residual on constant velocity")
# Paper-fidelity switches (issue 9): true = the paper's behaviour unless stated.
graph_per_step: true  # rebuild the radius graph at every future step from the predicted positions
goal_in_decoder_input: true  # deviation: the decoder GRU also sees G - p (false = goal only in h0)
intention_in_state: true  # the predicted intention enters the next state (shared by message passing)
intention_persistence: 4.0  # intention logits += W one-hot(last observed action), W = 4 I at init (0: off)
vehicle_persistence_bias: 12.0  # outside training, + b on the last observed action's logit (vehicles; paper: 0; chosen on validation, docs/loki_model_choices.md, "Persistence bias")
pedestrian_persistence_bias: 16.0  # (pedestrians; chosen on a held-out simulation, evaluate --stage heldout)
persistence_bias_in_decoder: false  # true: the rollout is conditioned on the biased intentions too (docs/loki_model_choices.md, "Persistence bias")
intention_dropout: 0.3  # Dropout after each hidden layer of the intention heads (paper: none; docs/loki_model_choices.md, "Intention dropout")
goal_dropout: 0.0  # and of the goal decoder D
dropout_masks: bernoulli  # torch's masks (every committed run); uniform: thresholded uniform draws, ~9 % faster training steps, another random stream (docs/loki_model_choices.md, "Dropout masks")
intent_weight_power: 0.5  # 1 = the paper's inverse-frequency intention weights; 0.5 = their square root
agent_radius: 20.0  # m, agent-agent edges (supplement B.3)
road_radius: 35.0  # m, road entrance/exit -> agent edges
scene_context: none  # beyond the paper: c reads the last observed scene graph (models.observed_scene) for the decoder's h0 (decoder), also for the goal network (goal), or for the decoder and the pedestrians' goals only (goal_pedestrians); none = the paper
traffic_light_input: false  # beyond the paper: the encoder also reads the camera view's traffic-light colours and whether the agent is on the ego's road (schema.SIGNAL_COLUMNS): true (every agent) | vehicles (pedestrians read 'unknown')
