# @package _global_
# EvolveGraph (reimplementation, no published ETH/UCY numbers) on ETH/UCY. Double-stage training:
# static graph first, then the dynamic re-encoding (the unofficial config: 20 static + 100 dynamic
# epochs; here counted in steps). Adam 1e-3 (unofficial config). Scored per agent.
defaults:
  - override /data: ethucy
  - override /model: evolvegraph

experiment_name: evolvegraph_ethucy
model:
  input_scale: 1.0  # pedestrians: metres
  reencode_every: 4  # 1.6 s at 2.5 Hz
  static_steps: ${schedules.${schedule}.static_steps}  # optimisation steps with the static graph
system:
  lr: 1.0e-3
schedules:  # paper: the unofficial 20 static + 100 dynamic epochs (36 batches of 64 ZARA1 windows)
  paper: {epochs: 120, static_steps: 700}
  cpu: {epochs: 5, static_steps: 36}  # 1 static + 4 dynamic epochs: ~18 CPU s per batch, ~1 h on one core
epochs: ${schedules.${schedule}.epochs}  # not trainer.max_epochs, so that debug presets still win
