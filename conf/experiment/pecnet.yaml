# @package _global_
# PECNet on the default LOKI-format data (vehicles and pedestrians). Scored with PECNet's own
# protocol (sample 20 endpoints, keep the one closest to the ground-truth endpoint); per-agent and
# joint are logged too. No gradient clipping (the original has none).
#
# Synth recipe (chosen on validation, docs/baselines_synth.md): the old setting (official
# optimal.yaml's Adam 3e-4, data_scale 20, 10 epochs) diverged within the first 10 steps (KLD
# ~1e24: positions of up to ~1,600 units, a car 80 m from its first observed point) and scored
# 0.894 / 6.276 m (test N = 20, pedestrian / vehicle). data_scale 1 (metres) trains stably: after
# the same 350 steps at 3e-4, val N = 20 0.647 / 2.890 m against 0.699 / 3.519 m at data_scale 5.
# Then Adam 1e-3 (as schedules.cpu of pecnet_ethucy) with a cosine decay over 40 epochs. Result
# (bl_pecnet_s1_lr1e-3_e40, 6 min 53 s wall): val N = 20 0.448 / 1.500 m, N = 1 0.816 / 3.066 m,
# ahead of constant velocity (0.493 / 3.265 m) at N = 20 on both.
defaults:
  - override /model: pecnet

experiment_name: pecnet
# Since 2026-12-24 data=synth trains on 4,294 windows (135 steps an epoch, 35 before): the epochs
# keep the steps the recipe was chosen with, as the LOKI recipe's do (40 x 35 = 1,400 steps; now 10 x 135 = 1,350).
epochs: 10
val_every: 10  # N = 1 and N = 20 validation once, at the end
model:
  data_scale: 1.0
system:
  lr: 1.0e-3
  protocol: endpoint
  scheduler:
    _target_: torch.optim.lr_scheduler.CosineAnnealingLR
    _partial_: true
    T_max: ${epochs}
trainer:
  gradient_clip_val: null
