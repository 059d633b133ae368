# @package _global_
# S-GAN on ETH/UCY (data.split=eth|hotel|univ|zara1|zara2), "SGAN-20V-20" of the paper's Table 1
# (model.pooling=true gives SGAN-20VP-20): Adam 1e-3 for G and D, batch 64 windows, 200 epochs
# (paper §3.6; 300 passes here, see below), 2 D batches per G batch, variety loss k = 20.
# Scored jointly (best of 20 per window, its evaluate_model.py). `schedule=cpu` shortens the schedule.
defaults:
  - override /data: ethucy
  - override /model: sgan

experiment_name: sgan_ethucy
model:
  pooling: false
  faithful: true  # reproduce the published numbers' code path
system:
  lr: 1.0e-3
  protocol: joint
# Paper §3.6: 200 epochs. The original counts num_epochs x windows / batch / d_steps iterations of
# 3 batches each (2 D + 1 G), i.e. 1.5 passes over the windows per "epoch"; ours are passes.
# cpu: 60 passes (40 original epochs), 3-9 CPU minutes per split, what docs/baselines_ethucy.md ran.
schedules:
  paper: {epochs: 300}
  cpu: {epochs: 60}
epochs: ${schedules.${schedule}.epochs}
trainer:
  gradient_clip_val: null  # G is clipped at 1.5 inside the manual step
