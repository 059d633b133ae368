# @package _global_
# Paper Tables 2 and 3, ablation "Ours": use_intention=false (IC), use_scene_graph=false (SG).
defaults:
  - /recipe: loki
  - override /model: loki

experiment_name: ours
model:
  use_intention: false
  use_scene_graph: false
  oracle_intention_hz: null
