# @package _global_
# The whole path (data, fit, checkpoints, test, metrics.json) in well under a minute on a CPU.
# Assumes data=synth (its `tiny` preset); for other data options use debug=limit.
defaults:
  - override /logger: csv
data:
  batch_size: 4
  limit_samples: 16
  source:
    preset: tiny
    extra_train_traffic_seeds: []  # no second simulation to generate for a smoke run
trainer:
  max_epochs: 1
  limit_train_batches: 3
  limit_val_batches: 1
  limit_test_batches: 1
  num_sanity_val_steps: 0
  log_every_n_steps: 1
