# @package _global_
# Paper Figure "annotation frequency": the full model (IC + SG) given ground-truth intentions seen at
# oracle_intention_hz (5 Hz data: 5, 2.5, 1.67, 1.25, 1) and held constant in between, e.g.
#   python -m loki_exp -m +experiment=ours_ic_oracle model.oracle_intention_hz=5,2.5,1.67,1.25,1
defaults:
  - /recipe: loki
  - override /model: loki

experiment_name: ours_ic_oracle_${model.oracle_intention_hz}hz
model:
  use_intention: true
  use_scene_graph: true
  oracle_intention_hz: 5.0
