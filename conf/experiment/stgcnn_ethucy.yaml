# @package _global_
# Social-STGCNN on ETH/UCY (data.split=eth|hotel|univ|zara1|zara2), the official hyper-parameters
# (train.sh / args.pkl): SGD lr 0.01 without momentum, StepLR(150 epochs, 0.2), 250 epochs, a
# gradient step per 128 windows (here: a batch of 128 windows; the original accumulates 128 single-
# window passes), model selection on validation. Scored per agent (its test.py).
# The full schedule fits a CPU (`schedule=cpu` keeps it); see docs/baselines_ethucy.md.
defaults:
  - override /data: ethucy
  - override /model: stgcnn
  - override /optimizer: sgd

experiment_name: stgcnn_ethucy
data:
  batch_size: 128
model:
  faithful: true  # reproduce the published numbers' code path
system:
  lr: 0.01  # SGD (optimizer=sgd), no momentum
  scheduler:
    _target_: torch.optim.lr_scheduler.StepLR
    _partial_: true
    step_size: 150
    gamma: 0.2
schedules:  # train.sh: 250 epochs; no gradient clipping in train.py. 3-8 CPU minutes per split.
  paper: {epochs: 250}
  cpu: {epochs: 250}
epochs: ${schedules.${schedule}.epochs}
trainer:
  gradient_clip_val: null
