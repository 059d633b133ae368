# @package _global_
# The constant-velocity reference (beyond the papers) on ETH/UCY (data.split=eth|hotel|univ|zara1|
# zara2): the velocity averaged over the last k = 5 observed frames; nothing is trained. A job of
# the `ethucy` sweep, so that its table reads every baseline next to a predictor that learns nothing.
# One forecast: its N = 20 figures equal its N = 1 ones.
defaults:
  - override /data: ethucy
  - override /model: cv

experiment_name: cv_ethucy
schedules:  # the sweep's profiles pick one; neither trains anything
  paper: {epochs: 0}
  cpu: {epochs: 0}
epochs: ${schedules.${schedule}.epochs}
