name: ours_ic_sg
seed: 42
model:
  _target_: loki_exp.models.loki.LokiModel
  use_intention: true
  use_scene_graph: true
  oracle_intention_hz: null
  encoder_hidden: 64
  goal_destination_sizes:
  - 2
  - 8
  - 16
  - 16
  goal_latent_sizes:
  - 80
  - 8
  - 50
  - 32
  goal_decoder_sizes:
  - 80
  - 1024
  - 512
  - 1024
  - 2
  edge_attr_sizes:
  - 8
  - 16
  - 16
  vehicle_intention_sizes:
  - 80
  - 256
  - 128
  - 8
  pedestrian_intention_sizes:
  - 80
  - 256
  - 128
  - 5
  trajectory_sizes:
  - 93
  - 80
  - 40
  - 2
  lambda_gpn: 1.0
  lambda_intent: 100.0
  lambda_traj: 200.0
  alpha_kl: 4.0
  alpha_goal: 1.0
  alpha_mode: 1.0
  mode_distance: squared
  position_weight: 0.0
  intention_goal: decoder
  goal_teacher_forcing: 1.0
  pedestrian_goal_teacher_forcing: null
  sigma_single: 0.0
  sigma_multi: 1.5
  goal_candidates: 200
  goal_anchors:
  - mode
  - constant_velocity
  - half_constant_velocity
  - stay
  pedestrian_sigma_multi: 2.0
  vehicle_scale: 1.0
  pedestrian_scale: 0.25
  agent_frame: true
  frame_min_speed: 1.0
  residual_velocity: true
  residual_base: cv
  pedestrian_residual_base: goal_when_moving
  goal_base_min_speed: 0.5
  goal_relative_to_cv: true
  cv_k_vehicle: 3
  cv_k_pedestrian: 8
  graph_per_step: true
  goal_in_decoder_input: true
  intention_in_state: true
  intention_persistence: 4.0
  vehicle_persistence_bias: 12.0
  pedestrian_persistence_bias: 16.0
  persistence_bias_in_decoder: false
  intention_dropout: 0.3
  goal_dropout: 0.0
  dropout_masks: bernoulli
  intent_weight_power: 0.5
  agent_radius: 20.0
  road_radius: 35.0
  scene_context: none
  traffic_light_input: false
windows:
  obs_len: 15
  pred_len: 25
  stride: 1
  intent_horizon: 4
  val_fraction: 0.1
  test_fraction: 0.2
  split_seed: 0
agent_radius: 20.0
road_radius: 35.0
