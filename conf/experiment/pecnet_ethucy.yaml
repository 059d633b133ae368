# @package _global_
# PECNet on ETH/UCY (data.split=eth|hotel|univ|zara1|zara2), the paper's Table 2 setting (social
# pooling + truncation trick sigma_T = 1.3, N = 20) with the official optimal.yaml hyper-parameters:
# Adam 3e-4, 650 epochs, ~512 people per batch, the KLD summed over the batch (faithful). ETH/UCY
# specifics the authors never released (reference/baselines.md §5): data_scale 170 (the repo's ETH
# notebook; maintainers quote 150-190), social radius 5 m (the original: 100 px on SDD).
# Scored with PECNet's endpoint-selected protocol. `schedule=cpu` gives the shorter schedule the
# CPU runs of docs/baselines_ethucy.md used.
defaults:
  - override /data: ethucy
  - override /model: pecnet

experiment_name: pecnet_ethucy
data:
  batch_size: 40  # windows; ~12 people per window on ZARA1, i.e. ~500 people as the original's 512
model:
  data_scale: 170.0
  social_radius: 5.0
  faithful: true  # KLD summed over the batch: the published numbers' code path (mean-KLD diverges, see docs)
system:
  lr: ${schedules.${schedule}.lr}
  protocol: endpoint
schedules:  # optimal.yaml: 650 epochs at 3e-4; cpu: ~100 epochs at 1e-3, ~45 CPU minutes per split
  paper: {epochs: 650, lr: 3.0e-4}
  cpu: {epochs: 100, lr: 1.0e-3}
epochs: ${schedules.${schedule}.epochs}  # not trainer.max_epochs, so that debug presets still win
trainer:
  gradient_clip_val: null  # the original does not clip
