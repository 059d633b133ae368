# @package _global_
# Social-STGCNN on the default LOKI-format data (vehicles and pedestrians; every agent of a scene is
# a graph node, scenes never interact). Scored per agent (the STGCNN protocol).
#
# Synth recipe (chosen on validation, docs/baselines_synth.md): the official optimiser (SGD 0.01
# without momentum, train.sh) is far too slow for the 35 steps an epoch of this benchmark: after
# 2,100 steps val N = 20 0.930 / 3.532 m (pedestrian / vehicle) against 0.809 / 2.407 m with Adam
# 1e-3 (the old 10-epoch default, 350 SGD steps, scored 1.294 / 5.106 m on test). Adam 3e-3 was no
# better (0.817 / 2.385 m at 1,400 steps), the paper's position-adjacency graph worse (0.927 /
# 2.782 m). A training step costs ~0.08 s, so the recipe affords many epochs, with a cosine decay.
# Result (bl_stgcnn_final, 5 min 24 s wall): val N = 20 0.865 / 2.301 m, N = 1 1.147 / 3.112 m:
# vehicles beat constant velocity (3.265 m), pedestrians (0.493 m) do not; pedestrians over-fit
# (training batches 0.540 m at N = 20 against 0.950 m on validation after 1,050 steps).
#
# Since 2026-12-22 (chosen on validation, seed 42, one thread; docs/baselines_synth.md): each step's
# Gaussian centred on the constant-velocity displacement (model.cv_base, k = 1 / 5 as model=cv) and
# pedestrians' displacements in quarter metres. Val N = 20 pedestrian / vehicle 0.462 / 2.533 m, N = 1
# 0.582 / 3.244 m: both agent types beat constant velocity at N = 20 (0.493 / 3.265 m); the base
# alone gave 0.553 / 2.425 and 0.723 / 3.055 m (pedestrians still behind), neither 0.865 / 2.301 and
# 1.147 / 3.112 m.
defaults:
  - override /model: stgcnn
  - override /optimizer: adam

experiment_name: stgcnn
# Since 2026-12-24 data=synth trains on 4,294 windows (135 steps an epoch, 35 before): the epochs
# keep the steps the recipe was chosen with, as the LOKI recipe's do (100 x 35 = 3,500 steps; now 26 x 135 = 3,510).
epochs: 26
val_every: 26  # N = 1 and N = 20 validation once, at the end
model:
  cv_base: true
  pedestrian_scale: 0.25
system:
  lr: 1.0e-3
  protocol: per_agent  # the STGCNN protocol
  scheduler:
    _target_: torch.optim.lr_scheduler.CosineAnnealingLR
    _partial_: true
    T_max: ${epochs}
