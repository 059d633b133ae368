# @package _global_
# EvolveGraph (reimplementation) on the default LOKI-format data. Adam 1e-3 (the unofficial config;
# the paper does not give it), gradient clipping 1.0 for the GRU rollouts. Scored per agent.
#
# Synth recipe (docs/baselines_synth.md): EvolveGraph is the most expensive baseline on a CPU
# (6 mode copies x 25 decoder steps with edge-type messages: ~3 s a training step of 32 scenes), so
# it gets few epochs, with a cosine decay to 0. model.static_steps (2000 in conf/model) is longer
# than any CPU run (35 steps an epoch): the dynamic re-encoding, which evaluation always uses, was
# then never trained. Half of the steps now train the static graph, the other half the dynamic one
# (the paper's double-stage training). Result (bl_evolvegraph_e8, 17 min 36 s wall): val N = 20
# 0.662 / 1.804 m, N = 1 1.011 / 3.542 m (pedestrian / vehicle): vehicles beat constant velocity
# (3.265 m), pedestrians (0.493 m) did not; still under-trained (the best-mode ADE falls every epoch
# and is lower on validation than on training).
# Pedestrians' own unit (1.25 m, a quarter of the vehicles' 5 m, as LOKI's per-type units) and the
# rollout started from the constant-velocity reference's displacement (mean of the last 5 for
# pedestrians, the last one for vehicles: model=cv's k) instead of the last one: val N = 20
# 0.377 / 1.876 m, N = 1 0.504 / 3.282 m (docs/baselines_synth.md).
defaults:
  - override /model: evolvegraph

experiment_name: evolvegraph
# Since 2026-12-24 data=synth trains on 4,294 windows (135 steps an epoch, 35 before): the epochs
# keep the steps the recipe was chosen with, as the LOKI recipe's do (8 x 35 = 280 steps; now 2 x 135 = 270, half of them static).
epochs: 2
val_every: 2  # N = 1 and N = 20 validation once, at the end
model:
  static_steps: 135  # half of 2 epochs x 135 steps
  pedestrian_input_scale: 1.25  # m per model unit for pedestrians (vehicles: input_scale 5 m)
  cv_k_pedestrian: 5  # the rollout starts from the mean of their last 5 observed displacements
system:
  lr: 1.0e-3
  protocol: per_agent
  scheduler:
    _target_: torch.optim.lr_scheduler.CosineAnnealingLR
    _partial_: true
    T_max: ${epochs}
