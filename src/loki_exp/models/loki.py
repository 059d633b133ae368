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
3. **Scene graph + prediction module**, decoder state h_i⁰ = [c_i, E_d(G_i)] (80), for each future step k:

   * edge attributes e_ij = MLP(8 → 16 → 16)(Δp_ij, v_j, v_i, v_j − v_i), recomputed from the current
     (predicted) positions and velocities;
   * message passing, one single-head TransformerConv(80, 80, edge_dim=16) over agent and road
     entrance/exit nodes:  h̃_i = W1 h_i + Σ_j α_ij (W2 x_j + W6 e_ij);
   * intentions  P(I_i^k) = softmax(MLP_veh(h̃_i)) (80→256→128→8) or softmax(MLP_ped(h̃_i)) (80→256→128→5);
   * velocity    V̂_i^k = MLP_traj([h̃_i, ι_i^k]) (93 → 80 → 40 → 2), p_i^{k+1} = p_i^k + V̂_i^k;
   * GRUCell update h_i^{k+1} = GRU([V̂_i^k, p_i^{k+1}, G_i − p_i^{k+1}, ι_i^k], h̃_i) (hidden 80).

Loss: L = λ1 L_GPN + λ2 L_int + λ3 L_traj with L_GPN = α1 KL + α2 ||Ĝ − G||², L_int the
inverse-frequency weighted cross-entropy, L_traj = ||V − V̂||₂ (λ = 1, 100, 200; α = 1, 1).

Choices where the paper is silent (each one a config switch or documented here). Measured on
the embedded benchmark (``small`` preset, validation split, 10 epochs of Adam 1e-3 one-cycle,
seed 0; vehicle / pedestrian ADE at N = 1; constant velocity 3.265 / 0.493 m; issue 9):

* **Training traffic** (``data.source.extra_train_traffic_seeds: [2, 3]`` in ``conf/data/synth.yaml``,
  and the recipe's 10 epochs; paper: LOKI's own 644 scenarios): the training split also holds every
  scenario of traffic draws 2 and 3 of the benchmark's simulation, new traffic on the same four
  networks (4,294 windows instead of 1,104; validation and test unchanged). Why: the model fitted the 45
  training scenarios' traffic rather than a rule that carries over. The main job of 19eb0a9 scored
  vehicles' N = 1 at 0.59 x the reference on the training split, 0.92 x on a traffic draw of the same
  networks (cars last seen moving 0.63 against 0.97 x; ``python -m loki_exp.results.by_action RUN
  --stage train|heldout_traffic``, ``results/probes/manoeuvres_in_progress/``), and decoding the
  true endpoint gives 0.40 x: the z = 0 goal is the gap. Traffic draw 1 (58 scenarios, ``evaluate
  --stage heldout_traffic``), one thread, N = 1 vehicles / pedestrians, against the reference's
  3.861 / 0.413 m: the ``small`` recipe, seeds 1 / 2 / 3 / 42, 3.471 / 3.442 / 3.458 / 3.513 m (mean
  0.90 x) and 0.390 / 0.391 / 0.389 / 0.386 m; twice the scenarios of one longer simulation
  (``data.source.preset=medium epochs=18``, scored on ``small``'s draw with ``--set
  data.source.preset=small``), seeds 42 / 1, **3.220 / 3.200 m** (0.83 x) and 0.398 / 0.392 m; the
  ``small`` split with draw 2 (``data.source.extra_train_traffic_seeds=[2] epochs=15``), seed 42,
  **3.244 m** (0.84 x) and **0.373 m** (0.90 x), lane changes 5.104 against 5.73-6.10 m, turns 4.784
  against 5.06-5.16 m, N = 20 pedestrians / vehicles 0.208 / 1.362 m against the main job's 0.215 /
  1.373 m (two threads). (``results/probes/training_traffic/``.) Validation, six scenarios, said the
  opposite for vehicles (draw 2: 2.656 / 0.460 m against the same seed's 2.581 / 0.450 m on
  ``small``), but its ratio to the reference (0.79 x) is an outlier against test's 0.90 x and the
  draw's 0.92 x, and the draw has ten times its scenarios: the draw decides, as for the traffic
  lights below. Earlier readings of ``medium`` (its own validation split against ``small``'s) and of
  half the training windows compared different splits or only validation, and are superseded here.
  Draw 3 as well (``[2,3] epochs=10``, 1,350 steps; seeds 1 / 42 against draw 2's seeds 1 / 2 / 42, the
  latter at 15 epochs): vehicles' N = 1 on the draw **3.076 / 3.148 m** (mean 0.806 x) against 3.225 /
  3.347 / 3.244 m (0.847 x), their N = 20 1.244 / 1.261 against 1.265-1.362 m, pedestrians' N = 1
  0.378 / 0.363 against 0.372-0.380 m, and their N = 20 0.2180 / 0.2118 m (0.520 x) against 0.2047-0.2096 m
  (0.502 x): 3.6 % worse, and 11 epochs do not undo it (0.2165 / 0.2104 m). Validation agrees for
  vehicles on seed 1 (2.466 against 2.568 m) and is level on seed 42. Kept for the vehicles; the
  pedestrians' N = 20 cost is the price.
* **Agent frames** (``agent_frame``, :class:`AgentFrame`): history, goal, velocities and edge
  features are expressed in each agent's frame (origin its last observed position, x along its
  motion, or its box heading below ``frame_min_speed``). In world coordinates the model stayed
  behind constant velocity (the previous default: 5.73 / 1.50 m on test after 20 epochs at 1e-4).
* **Residual on constant velocity** (``residual_velocity``, ``goal_relative_to_cv``): the trajectory
  head predicts a correction to the constant-velocity step (velocity averaged over the last
  ``cv_k_*`` frames, the :class:`ConstantVelocity` reference), and the CVAE models the endpoint
  minus the constant-velocity endpoint, so an untrained decoder already starts from the reference.
  With both and agent frames, 10 epochs gave 3.53 / 0.63 m. The pedestrians' base averages
  ``cv_k_pedestrian`` = 8 velocities, chosen on validation (constant velocity alone: k = 5 / 8 / 12
  0.493 / 0.478 / 0.494 m; the reference keeps the best of 1-5, as the issue defines it). The main
  job's recipe, one thread, validation, vehicles / pedestrians N = 1 ADE, N = 20 minADE: seed 1
  k = 5 2.655 / 0.508 m, 1.227 / 0.308 m against k = 8 2.699 / 0.480 m, 1.221 / 0.281 m; seed 42
  (k = 5 on two threads) 2.691 / 0.492 m, 1.262 / 0.283 m against 2.711 / 0.455 m, 1.353 / 0.265 m;
  seed 2 (with ``scene_context: decoder``, below) 0.490 against 0.473 m on pedestrians. Pedestrians
  gain 3-7 % at N = 1 in every seed; vehicles move by less than their seed spread. (Disclosure:
  constant velocity's test figures for k = 5 / 8 / 12 were seen before this validation check.)
  The vehicles' base averages ``cv_k_vehicle`` = 3 velocities (the reference keeps k = 1, its best
  on moving vehicles). Why: with k = 1 a resting car's base is the difference of two positions with
  3 cm annotation noise each, about 1 m in 5 s; of the validation cars last seen stopped 72.6 %
  end within 1 m, the k = 1 model's z = 0 forecast only 22 % of them (parked cars 42 % against
  100 %; ``python -m loki_exp.results.by_action RUN --stage val``). With k = 3, 43 % and 84 %. The
  main job's recipe, one thread, validation, k = 1 against k = 3, vehicles N = 1 ADE / N = 20
  minADE, pedestrians N = 20, vehicle intention accuracy / balanced accuracy: seed 42 2.725 / 1.281,
  0.277, 75.0 / 54.8 % against **2.547 / 1.145**, 0.267, 73.2 / 61.2 %; seed 1 2.699 / 1.221,
  0.281, 73.6 / 59.3 % against **2.554 / 1.175**, 0.278, 76.1 / 61.2 % (lane changes 2.80-3.06
  against 2.36-2.49 m at N = 1). Vehicles gain 5-7 % at N = 1 in both seeds; the intentions move
  within their seed spread (the resting cars' intention gap stays: 55.9 % of their frames against
  persistence's 74.4 %). At the current defaults (one thread, validation; ``results/probes/
  ours_ic_sg_cv_k_vehicle_{2,5}_seed*``), k = 5, seed 42: vehicles N = 1 2.608 m, N = 20 1.084 m;
  k = 2, seeds 42 / 1 / 2: 2.464 / 2.508 / 2.502 m and 0.991 / 0.980 / 1.028 m, against k = 3's
  ``table2_3`` seeds 1 / 2: 2.517 / 2.546 m and 0.998 / 1.031 m (0.4 and 1.7 % at N = 1), with the
  pedestrians' intention balanced accuracy 71.0 / 73.2 % against 73.8 / 77.7 %. Within the seed
  spread, so k stays 3.
* **Pedestrians' base** (``pedestrian_residual_base: goal_when_moving``, ``goal_base_min_speed``
  0.5 m/s; paper: none): a pedestrian whose constant-velocity speed is 0.5 m/s or more steps as a
  residual on (G − p) / steps left, straight for its goal; slower ones, and every vehicle, keep the
  constant-velocity step. Why: given the true endpoint the pedestrians' decoder on the cv base ended
  far from it (0.290 m ADE on the training split against 0.159 m for the straight path there,
  ``python -m loki_exp.results.goal_bounds RUN --stage train``), and on it walkers overshoot (held-out,
  ``by_action --stage heldout``: the seed-42 run ends them 5.74 m ahead, the truth 5.56 m; this
  base's seed-1 run 5.55 m). The goal base for every pedestrian (``goal``, below) walked those
  waiting to cross off the kerb. The main job's recipe, one thread, seeds 1 / 2 / 3 / 42 against the same seeds on the cv base (the
  ``table2_3`` runs and ``outputs/base_s42_t1``; ``results/probes/ours_ic_sg_pedestrian_residual_base_goal_when_moving_seed*``,
  ``results/heldout/probes/``), N = 1 ADE, change of the four seeds' mean: pedestrians −3.5 %
  on validation (0.446 / 0.468 / 0.456 / 0.450 against 0.469 / 0.489 / 0.469 / 0.457 m) and
  −3.7 % on the held-out simulation (0.462 / 0.465 / 0.459 / 0.454 against 0.467 / 0.490 / 0.475 /
  0.479 m), every seed better on both; vehicles 0.0 % on validation and +2.1 % held-out (3.212 /
  3.348 / 3.248 / 3.269 against 3.150 / 3.306 / 3.183 / 3.169 m, every seed worse); N = 20
  vehicles −5.6 % on validation and +2.2 % held-out, pedestrians +1.6 % and −1.0 %; intentions
  within 1 point. Held-out, seed 1, by last observed action (``by_action --stage heldout``):
  walkers 0.401 m (0.90 x the reference; the cv base's seed-42 run 0.95 x), stopped 0.89 x
  (0.995 x), waiting to cross 1.14 x (1.07 x). On a traffic draw of the training networks (``evaluate --stage heldout_traffic``,
  ``results/heldout_traffic/``), seed 42: pedestrians −3.2 %, vehicles +1.1 %. The default since
  2026-12-23: every split agrees on the pedestrians in every seed, the vehicles' cost is smaller and
  on two splits of three.
* **Observed scene before decoding** (``scene_context``, :mod:`loki_exp.models.observed_scene`; paper:
  none): c_i reads the last observed frame's scene graph once, c' = c + TransformerConv(c, e).
  Why: a pedestrian's constant-velocity endpoint error is 0.5 m or less for 66 % of validation
  pedestrians, and 15 % of them (stops, starts, corners) make 69 % of it; even on the training split
  the z = 0 goal is only 5 % closer to the endpoint than constant velocity (0.975 against 1.027 m;
  vehicles 3.82 against 5.97 m). With ``goal`` (the goal network conditions on c' too), seed 42,
  k = 8: the training split's pedestrian goals fit (0.437 m) but validation's do not (1.031 against
  1.051 m): N = 1 3.011 / 0.497 m, N = 20 1.075 / 0.280 m against 2.711 / 0.455 m, 1.353 / 0.265 m.
  With ``decoder`` (only h⁰ reads c'): seeds 1 / 2 / 42 gave 2.741 / 0.473, 2.697 / 0.473 and
  2.720 / 0.470 m at N = 1, 1.213 / 0.282, 1.229 / 0.268 and 1.186 / 0.261 m at N = 20, vehicle
  intentions 74.8, 76.3 and 76.6 % (k = 8 without it, seeds 1 / 42: 2.699 / 0.480 and 2.711 /
  0.455 m, 1.221 / 0.281 and 1.353 / 0.265 m, 73.6 and 75.2 %). Every difference is within the
  seed spread, so the default stays the paper's ``none``: 45 training scenarios are too few to
  learn, rather than memorise, what the scene says about a goal.
* **Units per agent type** (``vehicle_scale`` 1 m, ``pedestrian_scale`` 0.25 m): a pedestrian's
  step is ~8x shorter than a car's; in one unit its errors hardly counted in the loss, and even with
  its ground-truth goal the decoder was no better than constant velocity for pedestrians
  (0.50 vs 0.49 m). Per-type units: 0.53 m with the sampled goal, 0.40 m with the true one.
* **The N = 1 goal** (``alpha_mode``, beyond the paper's L_GPN): ||D(c, z = 0) − G||² is added to
  L_GPN, so the truncation trick's z = 0 goal is trained as the conditional mean. Decoding the
  ground-truth goal gives 1.67 m on vehicles, the z = 0 goal 3.53 m: the goal, not the decoder,
  limits N = 1; with the term 3.48 m (its endpoint error 7.0 m against constant velocity's 8.2 m).
  Without it at today's defaults (``model.alpha_mode=0``, seed 42, one thread, validation,
  ``results/probes/ours_ic_sg_alpha_mode_0_seed42``), against the default's same-seed run: N = 1
  3.261 / 0.503 m against 2.547 / 0.458 m, N = 20 1.175 / **0.249** m against 1.145 / 0.267 m,
  vehicle intentions 79.4 / 55.2 % against 73.2 / 61.2 % (persistence 80.9 / 65.6 %). Without the
  term the z = 0 goal of a resting car is "stay" (92 % of the cars last seen stopped are kept
  within 1 m against 43 %; ``by_action --stage val``), which the intention heads read, but moving
  agents' N = 1 goals fall short; the pedestrians' N = 20 goals spread better. A heavier term
  (``model.alpha_mode=3``, seeds 1 / 2, one thread, validation; ``results/probes/
  ours_ic_sg_alpha_mode_3_seed*``) is worse: vehicles N = 1 2.659 / 2.580 m against the ``table2_3``
  seeds' 2.517 / 2.546 m, pedestrians N = 20 0.262 / 0.257 against 0.251 / 0.243 m; the weight stays 1.
* **KL weight** (``alpha_kl`` = α1 = 4; paper: 1): the paper gives α1 = α2 = 1 but not the units of
  G, and the balance of the two terms depends on them (here offsets from the constant-velocity
  endpoint in metres for vehicles and 0.25 m for pedestrians; at α1 = 4 training ends with a
  reconstruction term of ~5 units² and a KL of ~1.6 nats, at 16 ~19 and ~0.5). At α1 = 1 the
  posterior held more than the prior's draws reproduce: of the 20 goals of a car last seen stopped,
  6.3 % end within 1 m, while 72.6 % of those cars do (α1 = 16: 12.2 %; parked cars 8.4 → 60.9 %;
  pedestrians' draws 5.1 % against their truth's 5.0 %; ``by_action --stage val``). The main job's
  recipe, one thread, validation, N = 1 vehicles / pedestrians, N = 20 at σ = 1.5, vehicle intention
  accuracy / balanced accuracy (``results/probes/ours_ic_sg_alpha_kl_*``):

  ======  ===============================================  ===============================================
  α1      seed 42                                          seed 1
  ======  ===============================================  ===============================================
  1       2.547 / 0.458 m, 1.145 / 0.267 m, 73.2 / 61.2 %  2.554 / 0.479 m, 1.175 / 0.278 m, 76.1 / 61.2 %
  4       2.537 / 0.457 m, 1.033 / 0.252 m, 72.8 / 57.8 %  2.517 / 0.469 m, 0.992 / 0.269 m, 76.7 / 61.3 %
  8       2.568 / 0.461 m, 0.926 / 0.252 m, 75.3 / 57.2 %
  16      2.543 / 0.471 m, 0.902 / 0.264 m, 73.8 / 57.2 %  2.563 / 0.488 m, 0.834 / 0.254 m, 76.4 / 60.2 %
  ======  ===============================================  ===============================================

  Larger weights help the vehicles' N = 20 most and cost pedestrians 2-3 % at N = 1 (16, both
  seeds); 4 is the weight that costs no N = 1 figure in either seed. With it the pedestrians' N = 20
  σ was chosen again (``pedestrian_sigma_multi``; vehicles keep 1.5; ``python -m loki_exp.evaluate
  RUN --stage val --set model.pedestrian_sigma_multi=S``): S = 1.5 / 2.0 / 2.5 gave pedestrians
  0.252 / **0.246** / 0.253 m (seed 42) and 0.269 / **0.251** / 0.249 m (seed 1), vehicles 1.033 /
  1.060 / 1.066 and 0.992 / 0.998 / 0.994 m: 2.0. (α1 = 16 with S = 2.5: pedestrians 0.246 / 0.239 m.)
* **Goal teacher forcing** (``goal_teacher_forcing``, paper: 1): the paper decodes the ground-truth
  goal in training. Decoding the z = 0 goal for half of the agents gave a better N = 1 (3.00 vs
  3.19 m on vehicles) but a worse N = 20 (2.40 vs 2.23 m minADE): the default follows the paper.
* **N = 20 goals** (``goal_candidates``, ``sigma_multi``; paper: 20 draws at σ = 1.1): test-time
  settings (``python -m loki_exp.evaluate RUN --stage val --set model.goal_candidates=M --set
  model.sigma_multi=S``). 20 independent draws pile up near the mode; the 20 k-means centres of M
  draws (:mod:`loki_exp.models.goal_selection`) cover the distribution. On the intention-dropout
  model's validation split (minADE vehicles / pedestrians / turn): 20 draws at σ = 2.0 (the previous
  default, chosen over 1.1 / 1.5 in an earlier run: 1.655 / 1.591 / 1.547 m on vehicles) 1.369 /
  0.288 / 2.542 m; M = 100 at σ = 1.0 / 1.5: 1.256 / 0.306 / 2.391 and 1.244 / 0.282 / 2.341 m;
  M = 200 at σ = 1.0 / 1.5 / 2.0: 1.216 / 0.297 / 2.321, **1.226 / 0.274 / 2.135** and 1.354 /
  0.270 / 2.227 m; M = 400 at σ = 1.5: 1.232 / 0.270 / 2.079 m. Default M = 200, σ = 1.5.
  ``pedestrian_sigma_multi`` gives pedestrians a σ of their own (without candidates, σ_ped = 3 / 4
  gave pedestrians 0.282 / 0.285 m against 0.286 m but vehicles 1.467 / 1.470 m against 1.435 m:
  pedestrians' futures reach vehicles through the scene graph), so it stayed null at α1 = 1. With the
  candidates (the main job's checkpoint at k = 8, validation, ``python -m loki_exp.evaluate RUN --stage
  val --set model.pedestrian_sigma_multi=S``) S = 2.0 / 2.5 gave pedestrians 0.256 / 0.261 m against
  0.269 m at σ = 1.5, vehicles 1.295 / 1.305 m against 1.244 m: the same trade.
  At α1 = 4 the pedestrians' default is 2.0 (the KL weight, above). At α1 = 4 (the main job's
  checkpoint, validation, ``results/probes/goal_candidates/``) M = 500 / 1000 gave all agents
  0.513 / 0.514 m against 0.514 m (pedestrians 0.246 / 0.248 against 0.252 m, vehicles 1.058 /
  1.051 against 1.062 m) for 2.5 / 5 x the goal decoder's work: M stays 200.
* **Anchors among the N = 20 goals** (``goal_anchors: [mode, constant_velocity,
  half_constant_velocity, stay]``; paper: none): the N goals are the z = 0 goal (so the N = 1
  forecast is one of the N = 20), the constant-velocity endpoint, half its displacement, the last
  observed position, and N − 4 k-means centres of the candidates. The first two came first (the
  figures below); the last two followed, because the agents that slow down or stop (a car closing
  on a queue or a red light, a pedestrian at a crossing) end far short of constant velocity, where
  the candidates are as thin as near it. Their measurement: pedestrians' and vehicles' N = 20
  minADE against the two-anchor set, on the same draws (a diagnosis script decoding both
  sets, not committed), the main job's checkpoint and the probes of seeds 1-3 at the pedestrians'
  goal base, validation and a sixth (seeds) or third (main job) of the traffic draw's windows:
  adding ``stay`` alone, pedestrians −0.6 % (validation, range −1.5 to +0.2) and −0.9 % (traffic
  draw, −1.7 to +0.1), vehicles −0.8 % (−0.9 to −0.7) and −2.0 % (−3.3 to −0.3); adding both,
  pedestrians −0.1 % (−1.5 to +0.8) and −0.6 % (−1.2 to +0.7), vehicles **−2.7 %** (−3.6 to −1.2)
  and **−3.0 %** (−5.1 to −0.5), better for vehicles in all eight. The mean over both types picks
  both (−1.6 against −1.1 %); scored with ``evaluate --stage val`` (four against two anchors, the
  four checkpoints; ``results/probes/goal_anchors/``): vehicles −6.1 / −4.1 / −2.6 / −0.4 %,
  pedestrians −0.1 / +0.2 / +0.2 / +0.2 %; a quarter-turn of the constant-velocity displacement to either side
  (pedestrians at corners), 0.75 / 1.25 of it, and the point between the first two anchors gave
  −2.2 / +0.8 / −0.4 % on validation's pedestrians (main job), the quarter-turns −0.1 % on the
  traffic draw, and were left out. The first two anchors came from the pedestrians' endpoints, which pile up
  near constant velocity more than the σ_ped = 2 candidates do (66 % of validation pedestrians end
  within 0.5 m of it, below), and k-means spends its centres by the candidates' spread; anchors put
  two forecasts where the truth is densest. Test-time (``python -m loki_exp.evaluate RUN --stage
  STAGE --set '+model.goal_anchors=[mode,constant_velocity]'``; ``[]`` the previous default), N = 20
  minADE with against without. Validation, the main job's checkpoint and the probes of seeds 1 /
  2 / 3 at the pedestrians' goal base: pedestrians 0.236 / 0.233 / 0.237 / 0.224 m
  against 0.260 / 0.250 / 0.258 / 0.236 m (**−7.3 %**, every run), vehicles 1.026 / 0.988 / 0.964
  / 0.901 against 1.037 / 0.972 / 0.970 / 0.893 m (+0.2 %); the traffic draw (``--stage
  heldout_traffic``), the same four: pedestrians 0.216 / 0.214 / 0.215 / 0.213 against 0.238 /
  0.229 / 0.235 / 0.227 m (**−7.6 %**, every run), vehicles 1.432 / 1.384 / 1.355 / 1.379 against
  1.429 / 1.384 / 1.347 / 1.377 m (+0.2 %); ``results/probes/goal_anchors/``. N = 1 does not move. Tried as test-time patches (the main job's checkpoint and
  seed 1's on validation and on a quarter of the traffic draw's windows, not kept), pedestrians
  against 20 centres: 19 centres and the z = 0 goal −4.8 to −5.4 %; 19 centres and the
  constant-velocity endpoint −2.0 to −6.7 %; the two anchors as k-means centres that do not move
  (so the free centres avoid them) −5.1 to −7.7 % against −6.5 to −9.8 % for the two appended,
  vehicles −1.9 to +0.3 % against level; the appended anchors with σ_ped 2.5 worse than with 2.0
  in all three runs tried. The 16 free goals as k-medians centres of the candidates instead of
  k-means (each centre its cluster's geometric median, three Weiszfeld steps per update: the
  metric is a distance, not a squared one, so the centres weigh the candidates' far tail less;
  a monkeypatch of ``kmeans_goals``, ``results/probes/goal_selection_kmedians/``), the main
  job's checkpoint, validation, N = 20 minADE k-medians against k-means: pedestrians 0.238 /
  0.236 m, vehicles 0.985 / 0.964 m, turns 2.202 / 2.158 m (2026-12-24): left out.
* **Why pedestrians' N = 20 stays near 0.55x constant velocity**: the goal network sees only the
  agent's own history (the paper, as PECNet). For validation pedestrians, the ground-truth endpoint
  lies 4.33 units (0.25 m) from the constant-velocity endpoint on average and the z = 0 goal
  3.99 units from it (train split: 4.11 and 3.89): a pedestrian's departure from constant velocity
  (a corner, a crossing, a stop) is hardly predictable from its own track. The sampled goals'
  spread (σ = 1: 4.8 / 3.4 units along / across) matches that of the endpoints, so the best of 20
  is what 20 draws of an uninformative, calibrated distribution give (minFDE 0.49 m). On a
  held-out simulation (``evaluate --stage heldout``, 10,473 pedestrians; ``results/heldout/``) the
  main job's pedestrians reach 0.269 m, 0.54 x the reference; σ_ped = 1.5 / 2.5 give 0.267 / 0.274 m.
  The distribution is not the whole bound, though: its 20 centres under-cover the truth's peak at
  constant velocity, and anchoring two goals there (above) takes validation's pedestrians from
  0.53 to 0.48 x the reference (the main job's checkpoint, 0.260 → 0.236 m).
* **Why vehicles' N = 1 stayed near 0.9x constant velocity off validation** (the model trained on
  ``small``'s split alone; the figures below are of that model): the error is progress,
  not direction. On the traffic draw (``by_action --stage heldout_traffic``, the main job,
  ``results/diagnosis/``) the vehicles' mean endpoint error along their last observed step is
  7.47 m against the reference's 7.78 m (−4 %) and across it 3.30 against 4.03 m (−18 %); for the
  cars last seen moving, three in four of them, 7.84 against 8.11 m along and 2.36 against 2.31 m
  across. On validation the same cars' along error is 5.12 against 7.80 m (−34 %): its six
  scenarios are easier on progress than the traffic draw's 58 or test's 13 (N = 1 vehicles 0.79 x
  the reference on validation, 0.92 / 0.90 x there). How far a car gets in 5 s depends on lights
  and queues ahead that its own 3 s do not show. A diagnosis script (not committed; a third of the traffic draw's windows, 1,148 moving cars
  with a known endpoint) put a leader's gap and relative speed (the nearest agent ahead within 3 m of
  the car's line at the last observed frame) next to the model's own departure from constant
  velocity. As a linear fit of the truth's along-track departure, in-sample, the leader features
  add R² 0.22 → 0.28, and the mean absolute residual drops only 7.69 → 7.62 m. So a leader input
  would not buy the 6 % that issue 9's 0.85x needs. Cars within 20 m of a leader (780 of the
  1,148) are where the model loses to the reference: 6.16 against 6.03 m along error at 0-10 m,
  8.80 against 7.61 m at 10-20 m; beyond 20 m it wins (8.30 against 10.48 m at 20-40 m).
  It is bias, not the spread of one training: the mean of four runs' z = 0 forecasts (the main
  job and ``table2_3``'s seeds 1-3; ``results/probes/seed_ensemble/``) gives vehicles 0.856 x the
  reference on test and 0.886 x on the traffic draw, 1.7-2.5 % below its members' mean ratio (0.759 x
  on validation), for four times the training: not a default. Which bias: on its own training
  split the same model is at 0.59 x the reference (cars last seen moving 0.63 x, along-track error
  4.07 against 7.18 m), on the traffic draw 0.92 x (0.97 x, 7.84 against 8.11 m). It learnt the
  training scenarios' traffic; more traffic on the same networks is the lever that moved it
  ("Training traffic", above: 0.83-0.84 x on the draw with one more draw, 0.81 x with two).
* **Intention dropout** (``intention_dropout`` 0.3 after each hidden layer of both heads; paper: none):
  the heads overfit. In the 35-epoch default run the weighted intention cross-entropy was 0.113 on
  the training split against 2.301 on validation (both with teacher-forced goals); with dropout
  0.131 against 1.723, and on validation N = 1 2.619 / 0.474 m, N = 20 (20 draws, σ = 2) 1.369 /
  0.288 m, vehicle intention accuracy / balanced accuracy 75.3 / 59.4 % (pedestrians 91.8 / 77.3 %)
  against 2.608 / 0.485 m, 1.435 / 0.286 m, 74.5 / 53.2 % (91.8 / 75.0 %) without. Dropout 0.5
  (with the N = 20 goals above): 2.646 / 0.488 m, 1.184 / 0.272 m, 73.7 / 57.7 % against 0.3's
  2.619 / 0.474 m, 1.198 / 0.282 m, 75.3 / 59.4 %.
* **Dropout masks** (``dropout_masks``): ``bernoulli`` (:class:`~loki_exp.models.layers.BernoulliDropout`)
  gives torch's own dropout bit for bit, its masks drawn as the float64 uniforms torch's CPU
  Bernoulli kernel compares with 1 - p (~6 against ~11 ns an element; the intention heads' masks
  67 → 44 ms of op time a training step, ``benchmarks/op_times.py``). ``uniform``
  (:class:`~loki_exp.models.layers.UniformMaskDropout`) thresholds float32 uniform draws instead,
  ~3 ns an element (one thread, either thread count): a training step of 32 scenes x 20 agents
  went from 509-515 ms (torch's Bernoulli kernel) to 460-463 ms on one thread (two rounds, same
  process). Same regulariser, another random stream, so the default stays ``bernoulli``: every committed LOKI
  run used it and its command reproduces it bit for bit. Opt in for new sweeps
  (``model.dropout_masks=uniform``); the validation figures of both are in ``docs/running.md``.
* **Intention weights** (``intent_weight_power``): the paper's inverse frequencies (up to 40 for
  lane change against 0.4 for moving) made the model trade frame accuracy for rare classes
  (vehicles 63 % against 81 % for persisting the last action); their square root (0.5) gave 72 %.
* **Persistence prior** (``intention_persistence``, the gain g): each head's logits get
  W · one-hot(last observed action), W = g · I at init: intentions change rarely, so the head
  learns the changes. With g = 1 Adam could not grow W within the run (steps of ~lr): 69.5 % on
  test vehicles against persistence's 75.9 %.
* **Road nodes**: their only information is where they are, and that reaches the receiving agent
  through the edge attribute Δp (and the road's zero velocity); so every road node carries the same
  learned 80-d feature vector (``road_node_embedding``), which keeps the model translation invariant.
  Agents and road nodes share one softmax per receiving agent. Road outputs are discarded.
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
  samples); their logits are fixed at :data:`UNTRAINED_LOGIT`, so they are never predicted nor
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
  ``round(native_hz / oracle_intention_hz)`` future steps starting at step 0 and held constant in
  between, replace the predicted ι in training and test; where the held label is unknown the
  prediction is used.

Switches measured against the recipe without intention dropout and left off (each one full
35-epoch run, seed 42, validation split, 20 draws at σ = 2; that recipe: vehicles / pedestrians N = 1 ADE 2.608 / 0.485 m, N = 20 minADE
1.435 / 0.286 m, vehicle intention accuracy / balanced accuracy 74.5 / 53.2 %; constant velocity
3.265 / 0.493 m and persistence 80.9 / 65.6 %). The default with ``seed=1`` gave 2.619 / 0.507 m,
1.457 / 0.320 m and 77.5 / 60.0 %: seeds alone move pedestrians by 0.02-0.03 m and the vehicle
intentions by 3-7 points. No switch moved every figure the same way by more than that:

* ``position_weight`` 0.25 (L_traj += w · mean ||P − P̂||): decoding the ground-truth goal got much
  closer (vehicles 0.74 → 0.38 m, pedestrians 0.31 → 0.24 m ADE on validation agents with a full
  future), but the sampled goals did not: N = 1 2.622 / 0.477 m, N = 20 1.408 / 0.288 m,
  intentions 72.9 / 59.3 %. So the goal samples, not the decoder, bound N = 20.
* ``residual_base: goal`` (the step heads straight for G instead of keeping constant velocity),
  with ``position_weight`` 0.25: 2.624 / 0.481 m, 1.406 / 0.292 m, 73.4 / 52.4 %. For pedestrians
  only (``pedestrian_residual_base: goal``, at today's defaults, 2026-12-23; why: given the true
  endpoint the pedestrians' decoder ends far from it, 0.290 m ADE on the training split against 0.159 m
  for the straight path there, ``goal_bounds``; ``results/probes/ours_ic_sg_pedestrian_residual_base_goal_seed*``),
  seeds 1 / 2 against the ``table2_3`` seeds, pedestrians N = 1: validation 0.446 / 0.455 m against
  0.469 / 0.489 m (−6 %), the held-out simulation 0.498 / 0.503 m against 0.467 / 0.490 m (+4.5 %;
  vehicles +1.3 / +3.8 %, pedestrians' N = 20 −1.7 / −2.1 %). Validation has no waiting or
  stopped pedestrian, the held-out simulation has (``results/heldout/README.md``): left off.
  Held-out by last observed action (``by_action --stage heldout``): walkers 0.402 m against the main
  recipe's 0.421 m, pedestrians waiting to cross 0.955 against 0.599 m (13.2 % of them kept within
  1 m against 60.4 %; truth 75.2 %): the step straight for the goal walks them off. Hence the
  default ``goal_when_moving`` (above, "Pedestrians' base").
* ``mode_distance: euclidean`` (the z = 0 goal is the geometric median, the FDE-optimal point),
  with ``position_weight`` 0.25: intentions 75.4 / 60.3 % (a stopped vehicle's median goal is to
  stay), but N = 1 2.876 / 0.503 m.
* ``goal_teacher_forcing`` 0.5: 2.501 / 0.506 m, 1.348 / 0.324 m, 75.6 / 54.2 %: better vehicles,
  worse pedestrians.
* ``data.mirror`` (mirrored training windows): 2.640 / 0.494 m, 1.353 / 0.302 m, 71.5 / 58.3 %.

Measured with intention dropout 0.3 (validation, 20 draws at σ = 2; its own figures above:
2.619 / 0.474 m, 1.369 / 0.288 m, 75.3 / 59.4 %), left off:

* ``goal_dropout`` 0.2 (dropout in the goal decoder too): 2.678 / 0.495 m, 1.414 / 0.300 m,
  75.5 / 57.8 %; the goal loss's train / validation gap did not shrink (37.1 / 51.5 against 35.5 / 52.0).
* ``intent_weight_power`` 0 (unweighted cross-entropy): 2.635 / 0.485 m, 1.471 / 0.299 m, 72.2 / 49.3 %.
* ``goal_teacher_forcing`` 0.5: 2.562 / 0.502 m, 1.362 / 0.345 m, 79.4 / 59.3 %: vehicles better,
  pedestrians worse (their N = 20 by 0.06 m).
* ``intention_goal: mode`` (the intention loss on a second graph copy decoded from the z = 0 goal,
  the one N = 1 reads; 35 % longer epochs): 2.748 / 0.511 m, 1.497 / 0.334 m, 67.3 / 51.1 %; with
  ``position_weight`` 0.25: 2.584 / 0.492 m, 1.402 / 0.292 m, 71.7 / 53.8 %. Training the heads on the
  goal they are tested with made them worse, so the gap is not the teacher-forced goal alone.
* ``goal_teacher_forcing`` 0.5 for vehicles only (``pedestrian_goal_teacher_forcing`` 1), with the
  N = 20 goals above: 2.481 / 0.501 m, 1.134 / 0.277 m, 68.3 / 54.7 % against the default's 2.619 /
  0.474 m, 1.198 / 0.282 m, 75.3 / 59.4 %: vehicles' trajectories better, their intentions worse.
  At the vehicles' k = 3 base (seed 42, one thread; ``results/probes/ours_ic_sg_vehicle_goal_
  teacher_forcing_05_seed42``) only N = 20 gains: 2.576 / 0.467 m, **1.068** / 0.266 m, 72.1 /
  56.5 % against the default's 2.547 / 0.458 m, 1.145 / 0.267 m, 73.2 / 61.2 %.
* Half the training windows (``+data.limit_samples=552 epochs=70``, the same number of steps; the
  default recipe on two threads, whose own figures are 2.691 / 0.492 m, 1.262 / 0.283 m,
  73.3 / 56.7 %): 2.841 / 0.515 m, 1.144 / 0.283 m, 77.6 / 59.8 %. About 5 % worse at N = 1, no worse
  at N = 20. (Read on validation only; more traffic on the same networks is now the default, "Training
  traffic" above.)
* More training scenarios (``data.source.extra_train_seeds=[1,2]``: two more simulations of the
  ``small`` preset, on other networks, 3.7x the training windows, validation and test unchanged;
  ``epochs=10 val_every=10``, the same number of steps; seed 42, one thread;
  ``results/probes/ours_ic_sg_extra_train_seeds_1_2_epochs10_seed42``): 2.641 / 0.476 m, 1.059 /
  0.254 m, 70.3 / 58.3 % against 2.547 / 0.458 m, 1.145 / 0.267 m, 73.2 / 61.2 %. Worse at N = 1:
  validation and test share seed 0's four networks with its training split, and other networks'
  traffic does not stand in for them at this budget.
* Twice the scenarios on the same four networks (``data.source.preset=medium``: 4 x 32 scenarios,
  2,238 training windows against 1,104, validation 13 scenarios and 372 windows against 6 and 173;
  seed 42, one thread, validation; ``results/probes/ours_ic_sg_preset_medium_epochs{18,35}_seed42``,
  the reference ``results/probes/cv_preset_medium``). Model against the reference on that
  validation split, vehicles / pedestrians N = 1: 18 epochs (the main job's number of steps)
  3.045 / 0.479 m against 3.696 / 0.515 m (0.82 / 0.93 x), N = 20 1.339 / 0.272 m (0.36 / 0.53 x);
  35 epochs 3.164 / 0.473 m (0.86 / 0.92 x), 1.281 / 0.274 m. The main job's own validation ratios
  on ``small`` are 0.78 / 0.94 x and 0.51 x for pedestrians at N = 20: twice the data moves no ratio
  by more than the seed spread, and twice the steps make the vehicles' N = 1 worse. Validation's
  pedestrians now include the waiting and stopped ones that ``small``'s validation lacks
  (persistence 92.5 / 84.8 % accuracy / balanced accuracy against 90.1 / 68.8 %), and the model
  trails persistence there (88.5 / 75.2 %) as it does on ``small``'s test; the pedestrians'
  persistence bias b = 4 / 8 gives 90.9 / 81.7 and 92.1 / 84.3 % (python -m loki_exp.evaluate
  RUN --stage val --set model.pedestrian_persistence_bias=B; ``results/probes/persistence_bias/
  medium_e18_val_pedestrian_b*.json``), still below persistence's balanced accuracy. That compared
  ``medium``'s validation split with ``small``'s; scored on the same traffic draw (2026-12-24,
  "Training traffic" above) twice the scenarios take vehicles from 0.90 to 0.83 x. The preset stays
  ``small`` (its test split is the one the issues' targets name); its training split gained a
  traffic draw instead.
* Agent-agent edges to 40 m instead of the supplement's 20 m (``model.agent_radius=40
  data.agent_radius=40``, so that a vehicle sees the queue it will brake for; seed 42, one thread,
  validation; ``results/probes/ours_ic_sg_agent_radius_40*_seed42``): vehicles / pedestrians N = 1
  2.742 / 0.483 m, N = 20 0.952 / 0.249 m; with ``scene_context: decoder`` as well 2.654 / 0.469 m,
  0.909 / 0.242 m. The ``table2_3`` seeds 1-3 at the defaults (one thread) span 2.517-2.572 /
  0.464-0.489 m and 0.973-1.031 / 0.243-0.251 m: the vehicles' N = 1 is worse with either, their
  N = 20 up to 7 % better; left off.
* ``position_weight`` 0.25 at the KL weight 4 (seed 42, one thread, validation;
  ``results/probes/ours_ic_sg_position_weight_025_seed42``): 2.500 / 0.459 m, 0.993 / 0.248 m,
  72.0 / 58.8 % against the default's 2.537 / 0.457 m, 1.060 / 0.246 m, 72.8 / 57.8 % (N = 20 at
  σ_ped 2.0): vehicles 6 % better at N = 20 and 1.5 % at N = 1, lane changes 8 % worse at N = 1
  (3.033 against 2.820 m), pedestrians unchanged. One seed, and the vehicles' N = 20 moves by
  about 4 % between seeds: left off. (The pedestrians' N = 20 was its reason: their ground-truth
  goal decodes to 0.317 m, worse than the best of their 20 goals, ``goal_bounds`` below.)
* An exponential moving average of the weights (Lightning's ``EMAWeightAveraging``, decay 0.99, for
  validation and the checkpoints; ``+callbacks.ema._target_=lightning.pytorch.callbacks.EMAWeightAveraging
  +callbacks.ema.decay=0.99``, seed 42, one thread, ``results/probes/ours_ic_sg_ema_099_seed42``):
  2.535 / 0.458 m, 1.148 / 0.267 m, 73.5 / 61.1 % against 2.547 / 0.458 m, 1.145 / 0.267 m,
  73.2 / 61.2 %: the cosine schedule already ends on averaged-out weights.
* Traffic lights (``traffic_light_input``; paper: none, although LOKI annotates them in the camera
  view as environment labels): the encoder also reads, per observed frame, the colours of the lights
  in view (red, yellow, green, green arrow) and whether the agent is on the ego's road
  (:data:`~loki_exp.data.schema.SIGNAL_COLUMNS`, 21 + 5 inputs). Why: on simulation seed 0 (all splits)
  the moving cars on the ego's road travel 9.5 m in the next 5 s when its light is red and 25.2 m
  when green (30.7 / 22.2 m off it). Seeds 1-3, one thread (``results/probes/
  ours_ic_sg_traffic_light_input_seed*``), against the ``table2_3`` seeds, vehicles N = 1: validation
  2.772 / 2.656 / 2.700 m against 2.517 / 2.546 / 2.572 m (lane changes 4.40 / 4.40 / 3.81 against
  2.31 / 2.45 / 2.72 m), the held-out simulation 3.057 / 3.129 / 3.150 m against 3.150 / 3.306 /
  3.183 m; pedestrians and every N = 20 figure 1.6-1.8 % worse held-out, vehicle intentions level
  (``results/heldout/README.md``). The two splits rank it opposite ways for vehicles and alike, against
  it, for the rest: left off. (A sixth input tried and not kept, the agent's heading to the ego's,
  cos 2Δψ, so that crossing traffic could read the other phase, made seed 1 worse on both splits:
  vehicles / pedestrians 2.713 / 0.534 m on validation, 3.244 / 0.513 m held-out.) For vehicles only
  (``traffic_light_input: vehicles``, pedestrians read "unknown", 2026-12-23; ``results/probes/
  ours_ic_sg_traffic_light_input_vehicles_seed*``), seeds 1-3 against the ``table2_3`` seeds: held-out
  vehicles N = 1 3.116 / 3.065 / 3.131 m against 3.150 / 3.306 / 3.183 m (−3.4 %), pedestrians 0.479 /
  0.473 / 0.487 against 0.467 / 0.490 / 0.475 m (+0.5 %), N = 20 vehicles / pedestrians +1.4 / +0.6 %;
  validation vehicles 2.834 / 2.637 / 2.963 m against 2.517 / 2.546 / 2.572 m (+10.5 %; lane changes
  4.06 / 4.20 / 4.85 against 2.31 / 2.45 / 2.72 m). The same split of the verdict as for every agent:
  left off. The traffic draw of the training networks (``evaluate --stage heldout_traffic``, the
  split of the test split's kind) settles it, at the pedestrians' goal base, seed 1
  (``results/heldout_traffic/``): vehicles N = 1 3.658 against 3.471 m (+5.4 %; four seeds without
  the input span 3.44-3.51 m), as validation says (2.804 against 2.517 m), though the held-out
  simulation again prefers it (3.064 against 3.212 m). Left off.
* A single prediction as the mean of 20 goal draws' trajectories instead of z = 0 (test-time):
  pedestrians 0.528 / 0.562 m at σ = 1.0 / 1.5 against 0.492 m, vehicles worse too.
* Other single goals (test-time, the k = 5 main job's checkpoint, vehicles / pedestrians against the
  z = 0 goal's 2.691 / 0.492 m): its offset from the constant-velocity endpoint scaled by
  s = 0 / 0.5 / 0.75 / 1.25 / 1.5 gave 3.354 / 0.530, 2.919 / 0.514, 2.776 / 0.502, 2.672 / 0.486 and
  2.750 / 0.482 m (vehicle intention accuracy 78.9 / 77.0 / 75.2 / 71.4 / 69.5 % against 73.3 %);
  the geometric median (Weiszfeld) of 200 draws at σ = 0.5 / 1.0 / 1.5 gave 2.958 / 0.504,
  3.078 / 0.516 and 3.128 / 0.520 m. Shrinking towards constant velocity hurts, so the z = 0 goal is
  not over-confident; s > 1 helps pedestrians by 1-2 % (the decoder falls a little short of its
  goal) for worse vehicle intentions, and stays off. On the held-out simulation (the main job's
  checkpoint at the k = 3 / k = 8 bases, pedestrians only scaled, the same kind of patch, not kept,
  2026-12-22) s = 0.75 / 0.9 / 1 / 1.25 / 1.5 / 2 gave pedestrians 0.485 / 0.483 / 0.484 / 0.490 /
  0.500 / 0.531 m at N = 1: there the z = 0 goal is calibrated.

Why the vehicle intentions trail persistence (validation, the model without intention dropout): ``Stopped`` is
recalled 51 % of the time against persistence's 80 %. Decoding the ground-truth goal gives 88 %
frame accuracy, against 75 % with the z = 0 goal. The heads learnt, from teacher-forced goals, to
read the goal, and the z = 0 goal of a stopped car is the mean over "stays" and "drives off". The
following were tried and did not close the gap:
* adjusting the logits by the training class weights: 74.8 to 74.9 %;
* averaging the intentions over 20 sampled goals: 73.6 %.

With intention dropout (the default; validation, N = 1) the per-class recall is, model against
persistence: Moving 82.8 / 73.0 %, Stopped 55.7 / 79.7 %, Parked 97.2 / 100 %, Turn left 81.1 / 100 %,
Turn right 35.8 / 36.2 %, Lane change 3.6 / 4.4 %: the model foresees more departures than happen.
Adding a test-time bias b to the logit of the last observed action moves it monotonically towards
persistence (vehicles b = 2 / 4 / 8: 78.4 / 61.9, 80.1 / 63.4, 81.1 / 64.8 % accuracy / balanced
accuracy; persistence 80.9 / 65.6 %), while pedestrians, already ahead of persistence (91.8 / 77.3
against 90.1 / 68.8 %), peak at b = 3 (92.4 / 76.5 %). So the vehicle heads' departures from
persistence carry no net signal: when a stopped car drives off depends mostly on its signal, which
the model does not observe (LOKI annotates traffic lights in the camera view only; this model, as
the paper's, has no traffic-light input by default: ``traffic_light_input`` above).

That bias is now a switch, **persistence bias** (``vehicle_persistence_bias``,
``pedestrian_persistence_bias``; paper: none; default 12 for vehicles, 16 for pedestrians): outside
training, b is added to the last observed action's logit (W + b I in the persistence prior; in
training W is learnt and a fixed offset would only be learnt away). At KL weight 4 the vehicle
heads' departures still carry no net signal, and the bias now takes them past persistence on
validation. The main job's checkpoint (``outputs/main_job_kl4``, validation, N = 1, vehicles'
accuracy / balanced accuracy, vehicle ADE; ``python -m loki_exp.evaluate RUN --stage val --set
+model.vehicle_persistence_bias=B``): b = 0 77.8 / 61.0 %, 2.556 m; b = 4 / 8 / 12 / 16: 81.9 /
65.1, 83.2 / 66.4, 83.3 / 66.6, 83.2 / 66.6 %, 2.527 / 2.522 / 2.523 / 2.524 m; persistence 80.9 /
65.6 %. The same b for pedestrians too (a patched checkpoint, W + b I in both heads) lowers their
balanced accuracy from 76.0 % to 74.8 / 73.7 / 72.3 / 71.1 %, so validation kept them at 0 (a
held-out simulation did not, below). With b = 12 (the
best of both vehicle figures) for vehicles, validation / test (``results/probes/persistence_bias/``):

=============  =======================================  =======================================
checkpoint     validation: b = 12 (b = 0)               test: b = 12 (b = 0)
=============  =======================================  =======================================
main job       83.3 / 66.6 % (77.8 / 61.0), 2.523 m     76.2 / 61.3 % (69.6 / 55.0), 3.476 m
               (2.556)                                  (3.505)
sweep seed 1   81.4 / 65.7 % (76.7 / 61.3), 2.496 m     75.8 / 62.0 % (69.8 / 55.3), 3.320 m
sweep seed 2   80.2 / 60.8 % (75.0 / 50.5), 2.560 m     75.8 / 60.9 % (67.5 / 54.9), 3.329 m
sweep seed 3   81.9 / 66.0 % (73.7 / 59.3), 2.557 m     77.4 / 62.2 % (70.0 / 54.7), 3.342 m
persistence    80.9 / 65.6 %                            75.9 / 62.7 %
=============  =======================================  =======================================

(Sweep seeds' ADE at b = 0: 3.344 / 3.344 / 3.346 m on test.) Without the scene graph (``ours_ic``,
the sweep's seeds 1-3, validation) b = 12 gives 81.1 / 65.7, 80.9 / 65.6 and 81.1 / 65.7 %, which
is persistence's 80.9 / 65.6 % (its vehicle ADE +3.1, −0.1 and −1.1 %): there the heads' confident
departures are no better than none, while with the scene graph they beat persistence in three
checkpoints of four; what the neighbours do tells when a resting car leaves. So on test the vehicles' intentions
reach persistence's accuracy (75.8-77.4 against 75.9 %), and their balanced accuracy stays 0.5-1.8
points below; the vehicle ADE gains 0.1-0.8 %, pedestrians do not move.

Those figures conditioned the rollout on the biased intentions too (now
``persistence_bias_in_decoder=true``). That costs the agents outside the moving-vehicle category,
mostly resting cars, whose decoder never saw near one-hot intentions in training: on validation
(b = 12, the four checkpoints above, one thread) N = 1 ADE of all agents +0.3 / +1.0 / +1.6 / +1.0 %
and FDE +2.9 / +2.6 / +2.6 / +3.7 %, N = 20 minADE of all agents 0.5224 against 0.5137 m (main job).
With the bias on the predicted intentions only (the default, ``false``) every trajectory is the
unbiased model's and the vehicles' intentions gain as much (validation, accuracy / balanced
accuracy, output only against in the decoder): 82.0 / 66.1 against 83.3 / 66.6 %, 81.3 / 65.8
against 81.4 / 65.7 %, 81.4 / 63.6 against 80.2 / 60.8 %, 81.5 / 65.8 against 81.9 / 66.0 %
(``python -m loki_exp.evaluate RUN --stage val --set +model.vehicle_persistence_bias=12.0``). So
``conf/model/loki.yaml`` sets b = 12 for vehicles, on the predicted intentions only; the decision
rule "the last observed action unless the head is confident otherwise" is read off the heads, and
the rollout keeps the distribution it was trained on. The committed LOKI runs trained before it
were re-scored with it (a test-time switch: the same checkpoints, ``python -m loki_exp.evaluate RUN
--record --set +model.vehicle_persistence_bias=12.0``; results/README.md); the class default stays
0, the paper's model, so an older run's config rebuilds what it measured.

The pedestrians' bias was chosen on a held-out simulation (``python -m loki_exp.evaluate RUN --stage
heldout --set model.pedestrian_persistence_bias=B --set "system.num_samples=[1]"``: simulation seed 1
of the ``small`` preset, 58 scenarios on other networks, 10,473 pedestrian targets; files in
``results/heldout/``). The validation split, 6 scenarios, has no stopped pedestrian and few waiting
ones, and there the model led persistence at b = 0 (91.8 / 76.0 % against 90.1 / 68.8 %); on the
held-out simulation, as on test, it trails: the heads foresee crossings that do not start (waiting
pedestrians recalled 58.8 % against persistence's 79.9 %, crossing ones 58.7 against 48.9 %). The
main job's checkpoint, held-out, N = 1 pedestrians' accuracy / balanced accuracy (persistence
92.18 / 79.86 %): b = 0 89.79 / 75.49, 2 90.81 / 77.32, 4 91.26 / 78.30, 8 91.69 / 79.73, 12 91.90 /
80.23, **16 92.10 / 80.52**, 20 92.17 / 80.35, 24 92.18 / 80.11, 32 92.16 / 79.82 %. The vehicles'
on the same split (persistence 83.75 / 54.45 %): b = 0 77.29 / 48.84, 4 82.69 / 52.91, 8 84.37 /
54.18, **12 84.78 / 54.61**, 16 84.45 / 54.59, 20 84.10 / 54.51, 24 83.92 / 54.44 %. One rule, the
highest held-out balanced accuracy, gives 12 for vehicles (the value validation chose) and 16 for
pedestrians: ``conf/model/loki.yaml``. Trajectories do not move (the bias is on the reported
intentions only).

At the vehicles' k = 3 base (validation, seed 42; ``python -m loki_exp.results.goal_bounds RUN
--stage val`` and ``python -m loki_exp.results.by_action RUN --stage val``): the vehicle heads reach
87.3 % with the ground-truth goal, 73.2 % with the z = 0 goal (persistence 80.9 %). The goal
distribution does not hold the resting cars' "stay": 72.6 % of the cars last seen stopped end
within 1 m, the z = 0 forecast keeps 42.6 % of them there and only 6.3 % of the 20 samples do
(parked cars: 100 %, 84.2 %, 8.4 %). Taking the N = 1 goal of vehicles slower than 0.5 m/s from the most populated of 10
k-means clusters of 200 draws (σ = 1; a test-time patch, not kept) raised vehicle intentions to
77.6 %, still below persistence, and cost vehicles 2.4 % of N = 1 ADE (2.609 against 2.547 m).
Reading the N = 1 intentions from the class probabilities averaged over goal draws (the z = 0
trajectory kept; test-time patch, not kept): 20 draws at σ = 1 gave vehicles 77.6 / 59.6 %
(accuracy / balanced) and pedestrians 89.5 / 69.2 % against z = 0's 73.2 / 61.2 % and 91.5 /
76.8 %; the 20 k-means centres of 200 draws at σ = 1.5, 59.2 / 45.1 % and 91.1 / 72.0 %.

**Where the intention heads stand** (the main job of 19eb0a9, N = 1; ``python -m
loki_exp.results.by_action outputs/main_job_19eb0a9 --stage val|heldout_traffic [--set
model.vehicle_persistence_bias=0 --set model.pedestrian_persistence_bias=0]``, columns ``departs from
reference`` and ``right when departing``; ``results/diagnosis/by_action_main_job_19eb0a9_*.csv``).
Without the bias the heads depart from the last observed action on 24.2 / 19.8 % of the vehicles'
frames (validation / traffic draw) and are right on 39.1 / 22.0 % of those; pedestrians 4.6 / 4.6 %,
right on 55.2 / 14.3 %. Most departures are resting cars that the heads send off: cars last seen
stopped, 49.5 / 36.2 % of their frames depart, right on 33.5 / 14.1 %. With the default biases the
departures shrink to 1.6 / 1.9 % (right 69.5 / 48.6 %) for vehicles and 0.2 / 0.6 % (100 / 21.7 %)
for pedestrians, so the reported intentions are persistence but for few frames, and balanced
accuracy can only follow persistence's. Logit adjustment for the balanced score, logits + b ·
one-hot(last) + α log w (w the training class weights ∝ π^−½, so α = 2 divides by the class prior;
a test-time patch over b 0-16 and α 0-4 on a dump of the heads' logits, not kept), does not pass
persistence on both splits: the traffic draw's best are vehicles 85.78 / 55.46 % (α = 4, b = 16)
against 85.79 / 55.79 %, pedestrians 94.81 / 88.19 % against 95.13 / 88.64 %, while the held-out
simulation already passes at the default (vehicles 84.87 / 54.77 % against 83.75 / 54.45 %;
α = 2 changes it by 0.01-0.3 points). Balanced accuracy above persistence needs heads that foresee
changes of action, which the decoder's rollout from the z = 0 goal does not carry (with the
ground-truth goal the vehicle heads reach 87.3 %, above).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch_geometric.nn import TransformerConv

from loki_exp.data import schema
from loki_exp.data.batch import Forecast, SceneBatch, SceneSample
from loki_exp.models.agent_frame import AgentFrame, type_units
from loki_exp.models.agent_graph import observed_edges, scene_pairs
from loki_exp.models.base import ForecastModel
from loki_exp.models.cv import ConstantVelocity
from loki_exp.models.goal_cvae import GoalCVAE
from loki_exp.models.goal_selection import kmeans_goals
from loki_exp.models.layers import mlp, rows
from loki_exp.models.observed_scene import ObservedSceneContext, relative_motion

log = logging.getLogger(__name__)

NUM_INTENT_INPUTS = schema.NUM_VEHICLE_INTENTS + schema.NUM_PEDESTRIAN_INTENTS  # 13
NUM_LANE_FLAGS = len(schema.LANE_COLUMNS)  # 6
ENCODER_INPUTS = 2 + NUM_INTENT_INPUTS + NUM_LANE_FLAGS  # 21
NUM_SIGNAL_FLAGS = len(schema.SIGNAL_COLUMNS)  # 5, with traffic_light_input (beyond the paper)
#: Logit given to the classes a head is never trained on (None, Cut in): out of every softmax.
UNTRAINED_LOGIT = -1.0e4


#: The anchors on the constant-velocity path: the share of its displacement their endpoint lies at.
ANCHORS_ALONG_CONSTANT_VELOCITY = {"constant_velocity": 1.0, "half_constant_velocity": 0.5, "stay": 0.0}
#: Fixed goals that ``goal_anchors`` can put among the N > 1 goals (:meth:`LokiModel.anchor_goals`).
GOAL_ANCHORS = ("mode", *ANCHORS_ALONG_CONSTANT_VELOCITY)


def untrained_intent_mask(num_classes: int, scored: Sequence[int]) -> Tensor:
    """[C] bool: the classes of a head that are never trained nor predicted (all but the paper's scored ones)."""
    mask = torch.ones(num_classes, dtype=torch.bool)
    mask[list(scored)] = False
    return mask


@dataclass
class DecoderOutput:
    """Rollout of the scene graph + prediction module over N = K·A agent nodes (agent frames)."""

    velocity: Tensor  # [N, T_fut, 2] per-frame displacement in the agent's frame, model units
    vehicle_logits: Tensor | None  # [N, T_fut, 8]
    pedestrian_logits: Tensor | None  # [N, T_fut, 5]

    def copy(self, index: int, num_agents: int) -> DecoderOutput:
        """The rows of graph copy ``index`` (copies are stacked in blocks of ``num_agents``)."""
        block = slice(index * num_agents, (index + 1) * num_agents)
        pick = lambda x: x[block] if x is not None else None
        return DecoderOutput(self.velocity[block], pick(self.vehicle_logits), pick(self.pedestrian_logits))


@dataclass
class CandidateEdges:
    """Edges a step may use over nodes [K·A agents, R roads]: (sender, receiver) and each one's radius.

    With a per-step graph these are all same-scene pairs, kept at a step when the two nodes are
    within ``radius``; with the fixed graph they are the batch's edges, always kept.
    """

    index: Tensor  # [2, E] (sender, receiver); receivers are agents
    radius: Tensor  # [E] metres (inf: always kept)


@dataclass
class IntentionRows:
    """Which of the N decoder nodes run which intention head: fixed over a rollout, so found once."""

    vehicle: Tensor  # [Nv] node indices
    pedestrian: Tensor  # [Np]
    vehicle_last_action: Tensor  # [Nv] the last observed action, the persistence prior's row
    pedestrian_last_action: Tensor  # [Np]
    vehicle_none: Tensor  # [Np, 8] a pedestrian's vehicle part of ι: one-hot None
    pedestrian_none: Tensor  # [Nv, 5] a vehicle's pedestrian part of ι
    zeros: Tensor  # [N, 13]

    @classmethod
    def of(cls, is_vehicle: Tensor, last_action: Tensor, dtype: torch.dtype) -> IntentionRows:
        vehicle, pedestrian = is_vehicle.nonzero().squeeze(1), (~is_vehicle).nonzero().squeeze(1)
        none = lambda index, num, count: F.one_hot(torch.tensor(index, device=is_vehicle.device), num).to(dtype).expand(count, -1)
        return cls(vehicle, pedestrian, last_action[vehicle], last_action[pedestrian],
                   none(schema.VEHICLE_NONE, schema.NUM_VEHICLE_INTENTS, pedestrian.numel()),
                   none(schema.PEDESTRIAN_NONE, schema.NUM_PEDESTRIAN_INTENTS, vehicle.numel()),
                   torch.zeros(is_vehicle.numel(), NUM_INTENT_INPUTS, dtype=dtype, device=is_vehicle.device))

    @cached_property
    def vehicle_last_one_hot(self) -> Tensor:
        """[Nv, 8] one-hot last observed action: where the persistence bias goes."""
        return F.one_hot(self.vehicle_last_action, schema.NUM_VEHICLE_INTENTS).to(self.zeros.dtype)

    @cached_property
    def pedestrian_last_one_hot(self) -> Tensor:
        """[Np, 5]"""
        return F.one_hot(self.pedestrian_last_action, schema.NUM_PEDESTRIAN_INTENTS).to(self.zeros.dtype)

    def scatter(self, logits: Tensor, index: Tensor) -> Tensor:
        """[rows ``index`` of one type, T, C] logits -> [N, T, C], the other type's rows at :data:`UNTRAINED_LOGIT`."""
        return logits.new_full((self.zeros.shape[0], *logits.shape[1:]), UNTRAINED_LOGIT).index_put((index,), logits)


def _oracle_one_hot(labels: Tensor, probabilities: Tensor) -> Tensor:
    """The oracle's one-hot where its label is known (not :data:`IGNORE_INTENT`), else ``probabilities``."""
    one_hot = F.one_hot(labels.clamp(0, probabilities.shape[-1] - 1), probabilities.shape[-1]).to(probabilities)
    return torch.where((labels != schema.IGNORE_INTENT)[:, None], one_hot, probabilities)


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


class SceneGraphDecoder(nn.Module):
    """The paper's "scene graph + prediction module": one recurrent step per future frame.

    Per step k, over agent nodes (K goal samples stacked) and road entrance/exit nodes:
    edges (per-step radius graph or the fixed one) → e_ij = MLP(Δp_ij, v_j, v_i, v_j − v_i) in the
    receiver's frame → h̃ = TransformerConv(h, e) → intentions P(I^k) = softmax(MLP_type(h̃)) →
    V̂^k = v_cv + MLP_traj([h̃, ι^k]) → p^{k+1} = p^k + V̂^k →
    h^{k+1} = GRU([V̂^k, p^{k+1}, (G − p^{k+1}), (ι^k)], h̃).
    """

    def __init__(
        self,
        state: int,
        edge_attr_sizes: Sequence[int],
        vehicle_intention_sizes: Sequence[int],
        pedestrian_intention_sizes: Sequence[int],
        trajectory_sizes: Sequence[int],
        use_intention: bool,
        use_scene_graph: bool,
        graph_per_step: bool,
        goal_in_decoder_input: bool,
        intention_in_state: bool,
        residual_velocity: bool,
        residual_base: str,
        intention_persistence: float,
        intention_dropout: float,
        dropout_masks: str,
        agent_radius: float,
        road_radius: float,
        vehicle_persistence_bias: float = 0.0,
        pedestrian_persistence_bias: float = 0.0,
        persistence_bias_in_decoder: bool = False,
        pedestrian_residual_base: str | None = None,
        goal_base_min_speed: float = 0.5,
    ) -> None:
        super().__init__()
        # Persistence prior of each head: logits += W · one-hot(last observed action), W = gain · I at
        # init (the intentions' counterpart of the constant-velocity residual; 0 switches it off).
        self.intention_persistence = intention_persistence
        self.vehicle_persistence = nn.Parameter(intention_persistence * torch.eye(schema.NUM_VEHICLE_INTENTS))
        self.pedestrian_persistence = nn.Parameter(intention_persistence * torch.eye(schema.NUM_PEDESTRIAN_INTENTS))
        # Outside training only: b added to the last observed action's logit, of the predicted
        # intentions and, with persistence_bias_in_decoder, of those the rollout is conditioned on.
        self.vehicle_persistence_bias, self.pedestrian_persistence_bias = vehicle_persistence_bias, pedestrian_persistence_bias
        self.persistence_bias_in_decoder = persistence_bias_in_decoder
        self.use_intention, self.use_scene_graph = use_intention, use_scene_graph
        self.graph_per_step = graph_per_step
        self.goal_in_decoder_input, self.intention_in_state = goal_in_decoder_input, intention_in_state
        pedestrian_residual_base = residual_base if pedestrian_residual_base is None else pedestrian_residual_base
        if residual_base not in ("cv", "goal"):
            raise ValueError(f"residual_base={residual_base!r}; expected 'cv' or 'goal'")
        if pedestrian_residual_base not in ("cv", "goal", "goal_when_moving"):
            raise ValueError(f"pedestrian_residual_base={pedestrian_residual_base!r}; expected 'cv', 'goal' or "
                             "'goal_when_moving'")
        self.goal_base_min_speed = goal_base_min_speed
        self.residual_velocity = residual_velocity
        self.residual_base, self.pedestrian_residual_base = residual_base, pedestrian_residual_base
        self.agent_radius, self.road_radius = agent_radius, road_radius
        self.edge_attr = mlp(edge_attr_sizes)
        self.road_node_embedding = nn.Parameter(0.1 * torch.randn(state))
        self.transformer_conv = TransformerConv(state, state, heads=1, edge_dim=edge_attr_sizes[-1])
        self.vehicle_intention_predictor = mlp(vehicle_intention_sizes, dropout=intention_dropout,
                                               dropout_masks=dropout_masks)
        self.pedestrian_intention_predictor = mlp(pedestrian_intention_sizes, dropout=intention_dropout,
                                                  dropout_masks=dropout_masks)
        self.trajectory_predictor = mlp(trajectory_sizes)
        gru_inputs = 4 + 2 * goal_in_decoder_input + NUM_INTENT_INPUTS * intention_in_state
        self.rnn_future = nn.GRUCell(gru_inputs, state)
        self.register_buffer("vehicle_untrained", untrained_intent_mask(
            schema.NUM_VEHICLE_INTENTS, schema.VEHICLE_SCORED_INTENTS), persistent=False)
        self.register_buffer("pedestrian_untrained", untrained_intent_mask(
            schema.NUM_PEDESTRIAN_INTENTS, schema.PEDESTRIAN_SCORED_INTENTS), persistent=False)

    # ------------------------------------------------------------------------------ the graph
    def candidate_edges(self, batch: SceneBatch, num_samples: int) -> CandidateEdges:
        """Edges over [K·A agents, R roads] for K stacked copies of the batch (no Python loop)."""
        a, k = batch.num_agents, num_samples
        device = batch.obs_pos.device
        if not self.use_scene_graph:
            return CandidateEdges(torch.zeros(2, 0, dtype=torch.long, device=device), torch.zeros(0, device=device))
        if self.graph_per_step:
            nodes_scene = torch.cat([batch.scene, batch.road_scene])
            recv, send = scene_pairs(nodes_scene)
            keep = recv < a  # road nodes never receive
            send, recv = send[keep], recv[keep]
            radius = torch.where(send < a, self.agent_radius, self.road_radius).to(batch.obs_pos.dtype)
        else:
            send, recv = observed_edges(batch)
            radius = torch.full(send.shape, float("inf"), device=device)
        offsets = (torch.arange(k, device=device) * a)[:, None]
        is_road = send >= a
        send_k = torch.where(is_road, send - a + k * a, send + offsets)  # roads shared by the copies
        recv_k = recv + offsets
        return CandidateEdges(torch.stack([send_k.reshape(-1), recv_k.reshape(-1)]), radius.repeat(k))

    # ---------------------------------------------------------------------------- intentions
    def intention_logits(self, h: Tensor, agents: IntentionRows) -> tuple[Tensor, Tensor]:
        """Each agent's own-type head only: [vehicle rows, 8] and [pedestrian rows, 5] logits, the
        untrained classes (None, Cut in) at :data:`UNTRAINED_LOGIT`, never predicted nor fed on."""
        logits_v = self.vehicle_intention_predictor(rows(h, agents.vehicle))
        logits_p = self.pedestrian_intention_predictor(rows(h, agents.pedestrian))
        if self.intention_persistence:
            logits_v = logits_v + rows(self.vehicle_persistence, agents.vehicle_last_action)
            logits_p = logits_p + rows(self.pedestrian_persistence, agents.pedestrian_last_action)
        return (logits_v.masked_fill(self.vehicle_untrained, UNTRAINED_LOGIT),
                logits_p.masked_fill(self.pedestrian_untrained, UNTRAINED_LOGIT))

    def persistence_biased(self, logits_v: Tensor, logits_p: Tensor, agents: IntentionRows) -> tuple[Tensor, Tensor]:
        """Outside training, each head's logits ([rows, C] of one step or [rows, T, C] of a rollout)
        with b on the last observed action's (the untrained classes' stay ~-1e4); in training, as
        they are (a fixed offset would be learnt away)."""
        if self.training:
            return logits_v, logits_p

        def biased(logits: Tensor, bias: float, one_hot: Tensor) -> Tensor:
            return logits + bias * (one_hot if logits.dim() == 2 else one_hot[:, None]) if bias else logits

        return (biased(logits_v, self.vehicle_persistence_bias, agents.vehicle_last_one_hot),
                biased(logits_p, self.pedestrian_persistence_bias, agents.pedestrian_last_one_hot))

    @staticmethod
    def intention_input(agents: IntentionRows, logits_v: Tensor, logits_p: Tensor, oracle: Tensor | None) -> Tensor:
        """ι [N, 13]: own-type probabilities (or the oracle's one-hot), the other type's part one-hot None."""
        vehicle_p, pedestrian_p = logits_v.softmax(-1), logits_p.softmax(-1)
        if oracle is not None:  # labels are in the agent's own vocabulary
            vehicle_p = _oracle_one_hot(rows(oracle, agents.vehicle), vehicle_p)
            pedestrian_p = _oracle_one_hot(rows(oracle, agents.pedestrian), pedestrian_p)
        vehicle_rows = torch.cat([vehicle_p, agents.pedestrian_none], dim=-1)
        pedestrian_rows = torch.cat([agents.vehicle_none, pedestrian_p], dim=-1)
        return agents.zeros.index_put((agents.vehicle,), vehicle_rows).index_put((agents.pedestrian,), pedestrian_rows)

    # ------------------------------------------------------------------------------- rollout
    def goal_base_rows(self, agent_type: Tensor, num_samples: int, frame: AgentFrame, cv_step: Tensor,
                       dt: float) -> Tensor | None:
        """[N, 1] True where a node (agent ``agent_type`` [A], K = ``num_samples`` copies) has a residual
        base that heads for its goal (``goal_when_moving``: pedestrians whose constant-velocity speed,
        ``cv_step`` [N, 2] per frame of ``dt`` s, is at least ``goal_base_min_speed`` m/s), when the
        nodes' bases differ; None when every node has ``residual_base`` (no per-row choice to make)."""
        if self.residual_base == self.pedestrian_residual_base:
            return None
        pedestrian = agent_type.repeat(num_samples) == schema.PEDESTRIAN
        if self.pedestrian_residual_base == "goal_when_moving":
            pedestrian_goal = frame.to_world(cv_step).norm(dim=-1) >= self.goal_base_min_speed * dt
        else:
            pedestrian_goal = torch.full_like(pedestrian, self.pedestrian_residual_base == "goal")
        return torch.where(pedestrian, pedestrian_goal, self.residual_base == "goal")[:, None]

    def residual_step(self, heads_for_goal: Tensor | None, cv_step: Tensor, to_goal: Tensor) -> Tensor:
        """The base the trajectory head's output is added to: the constant-velocity step or the step
        straight for G ((G − p) / steps left), per agent type (``residual_base``, ``pedestrian_residual_base``)."""
        if heads_for_goal is None:
            return cv_step if self.residual_base == "cv" else to_goal
        return torch.where(heads_for_goal, to_goal, cv_step)

    def forward(
        self,
        batch: SceneBatch,
        h: Tensor,
        goal: Tensor,
        cv_step: Tensor,
        frame: AgentFrame,
        num_samples: int,
        oracle: Tensor | None,
    ) -> DecoderOutput:
        """Unroll over T_fut steps for N = K·A agent nodes at once.

        ``h`` [N, state] initial states, ``goal`` [N, 2] and ``cv_step`` [N, 2] (the constant-velocity
        displacement per frame) in each agent's frame and model units, ``frame`` the frames of the N nodes.
        """
        n = h.shape[0]
        candidates = self.candidate_edges(batch, num_samples)
        is_vehicle = (batch.agent_type == schema.VEHICLE).repeat(num_samples)
        last_action = torch.where(
            batch.agent_type == schema.VEHICLE,
            ConstantVelocity.persisted_action(batch.obs_vehicle_action, schema.VEHICLE_NONE),
            ConstantVelocity.persisted_action(batch.obs_pedestrian_action, schema.PEDESTRIAN_NONE),
        ).repeat(num_samples)
        oracle = oracle.repeat(num_samples, 1) if oracle is not None else None
        agents = IntentionRows.of(is_vehicle, last_action, h.dtype)
        road_motion = torch.cat([batch.road_pos, torch.zeros_like(batch.road_pos)], dim=-1)  # static nodes
        road_nodes = self.road_node_embedding.expand(batch.road_pos.shape[0], -1)
        heads_for_goal = self.goal_base_rows(batch.agent_type, num_samples, frame, cv_step, batch.dt)
        pos = torch.zeros_like(goal)  # agent frame, relative to the last observed position
        vel = cv_step  # the observed velocity before the first step
        velocities, vehicle_logits, pedestrian_logits = [], [], []
        for k in range(batch.t_fut):
            world = frame.to_world(torch.stack([pos, vel], dim=1))  # [N, (position, velocity), 2] metres
            motion = torch.cat([torch.cat([frame.origin + world[:, 0], world[:, 1]], dim=-1), road_motion])
            edges = candidates.index
            if self.graph_per_step and edges.shape[1]:
                with torch.no_grad():  # which edges exist is not differentiable
                    send, recv = edges
                    near = (rows(motion, send) - rows(motion, recv))[:, :2].norm(dim=-1) <= candidates.radius
                edges = edges[:, near]
            edge_attr = self.edge_attr(relative_motion(motion, edges, frame))
            h = self.transformer_conv(torch.cat([h, road_nodes]), edges, edge_attr)[:n]
            if self.use_intention:
                logits_v, logits_p = self.intention_logits(h, agents)
                if self.persistence_bias_in_decoder:  # else on the reported intentions only, after the rollout
                    logits_v, logits_p = self.persistence_biased(logits_v, logits_p, agents)
                intention = self.intention_input(agents, logits_v, logits_p, oracle[:, k] if oracle is not None else None)
                vehicle_logits.append(logits_v)
                pedestrian_logits.append(logits_p)
            else:
                intention = h.new_zeros(n, NUM_INTENT_INPUTS)
            vel = self.trajectory_predictor(torch.cat([h, intention], dim=-1))
            if self.residual_velocity:  # the step that keeps constant velocity, or that heads straight for G
                vel = vel + self.residual_step(heads_for_goal, cv_step, (goal - pos) / (batch.t_fut - k))
            pos = pos + vel
            gru_in = [vel, pos]
            if self.goal_in_decoder_input:
                gru_in.append(goal - pos)
            if self.intention_in_state:
                gru_in.append(intention)  # neighbours read it at the next step's message passing
            h = self.rnn_future(torch.cat(gru_in, dim=-1), h)
            velocities.append(vel)
        if not self.use_intention:
            return DecoderOutput(torch.stack(velocities, dim=1), None, None)
        vehicle, pedestrian = torch.stack(vehicle_logits, dim=1), torch.stack(pedestrian_logits, dim=1)
        if not self.persistence_bias_in_decoder:
            vehicle, pedestrian = self.persistence_biased(vehicle, pedestrian, agents)
        return DecoderOutput(
            torch.stack(velocities, dim=1),
            agents.scatter(vehicle, agents.vehicle),
            agents.scatter(pedestrian, agents.pedestrian),
        )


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
        # Beyond the paper: the encoding reads the observed scene, for the decoder's h0 (decoder) or
        # for the goal network as well (goal).
        if scene_context not in ("none", "decoder", "goal"):
            raise ValueError(f"scene_context={scene_context!r}; expected 'none', 'decoder' or 'goal'")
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
        return (scene if self.scene_context == "goal" else c), scene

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
        gpn = self.alpha_kl * gpn_kl + self.alpha_goal * gpn_goal + self.alpha_mode * gpn_mode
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
