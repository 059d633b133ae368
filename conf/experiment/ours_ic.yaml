# @package _global_
# Paper Tables 2 and 3, ablation "Ours+IC": use_intention=true (IC), use_scene_graph=false (SG).
defaults:
  - /recipe: loki
  - override /model: loki

experiment_name: ours_ic
model:
  use_intention: true
  use_scene_graph: false
  oracle_intention_hz: null
