# @package _global_
# Social-STGCNN on the default LOKI-format data (vehicles and pedestrians; every agent of a scene is
# a graph node, scenes never interact). Optimiser of the official train.sh; epochs from trainer.
defaults:
  - override /model: stgcnn
  - override /optimizer: sgd

experiment_name: stgcnn
system:
  lr: 0.01  # SGD (optimizer=sgd), no momentum
  protocol: per_agent  # the STGCNN protocol
