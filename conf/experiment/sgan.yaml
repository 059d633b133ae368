# @package _global_
# S-GAN on the default LOKI-format data (vehicles and pedestrians); the GAN steps itself (manual
# optimisation), so Lightning's clipping is off.
#
# Synth recipe (chosen on validation, docs/baselines_synth.md): SGAN-20V-20, i.e. without the pooling
# module. S-GAN-P pools the raw relative positions of *every* agent of the scene; LOKI-format scenes
# are ~150 m across (pair distances median 48 m, max 145 m in a validation batch of 26 agents a
# scene), so the pooled vector reaches |P| ~ 56 on average (max 304) and the decoder's initial state
# |[c, z]| ~ 76 swamps the N(0, 1) noise: the 20 samples of an untrained model spread by 0.03 m
# (0.41 m without pooling), which is the old collapse (test N20 == N1, 3.09 / 9.79 m). Without
# pooling the variety loss falls 3.7 times faster (7.3 against 26.7 after 420 batches at 1e-3) and
# the samples differ. Adam 1e-3 (paper §3.6) with a cosine decay over 60 epochs (3e-3 was a little
# ahead after 420 batches, val N = 20 1.562 / 3.032 m against 1.632 / 3.662 m, but the GAN's N = 1
# jumps between validations by more than that; tests/test_configs.py pins 1e-3). Result
# (bl_sgan_final, 12 min 9 s wall): val N = 20 1.040 / 2.895 m (joint; per agent 0.615 / 2.110),
# N = 1 1.109 / 4.054 m: vehicles beat constant velocity (3.265 m), pedestrians (0.493 m) do not.
#
# Since 2026-12-22 (validation, seed 42, one thread; docs/baselines_synth.md): every decoded step is
# the constant-velocity displacement plus W_hd's offset (model.cv_base, k = 1 / 5 as model=cv). Val
# N = 20 (joint) 0.715 / 2.608 m, N = 1 0.619 / 3.486 m: all four ahead of the recipe before; with
# pedestrians' quarter-metre unit as well 0.690 / 2.523 and 0.699 / 4.090 m (3-4 % better at N = 20,
# 13-17 % worse at N = 1), left off. Pedestrians stay behind the reference (0.493 m) under the joint
# protocol (per agent: 0.494 m); with the protocol per scene and agent type (the metrics' since
# 2026-12-22) 0.615 / 2.554 m. The variety loss per window and type (model.variety_by_type) gave
# 0.699 / 2.378 m, N = 1 0.677 / 3.161 m, and is left off.
defaults:
  - override /model: sgan

experiment_name: sgan
# Since 2026-12-24 data=synth trains on 4,294 windows (135 steps an epoch, 35 before): the epochs
# keep the steps the recipe was chosen with, as the LOKI recipe's do (60 x 35 = 2,100 steps; now 16 x 135 = 2,160).
epochs: 16
val_every: 16  # N = 1 and N = 20 validation once, at the end
model:
  pooling: false  # SGAN-20V-20 (see above); true is S-GAN-P
  cv_base: true
system:
  lr: 1.0e-3
  protocol: joint  # the S-GAN protocol: best of N per scene
  scheduler:
    _target_: torch.optim.lr_scheduler.CosineAnnealingLR
    _partial_: true
    T_max: ${epochs}
trainer:
  gradient_clip_val: null
