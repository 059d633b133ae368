# @package _global_
# Reference (beyond the paper): constant velocity + persistence of the last observed action.
# Nothing is trained; the pipeline validates and tests it (loki_exp.pipeline.train).
defaults:
  - override /model: cv

experiment_name: cv
epochs: 0
