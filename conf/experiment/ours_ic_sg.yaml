# @package _global_
# Paper Tables 2 and 3, ablation "Ours+IC+SG": use_intention=true (IC), use_scene_graph=true (SG).
defaults:
  - /recipe: loki
  - override /model: loki

experiment_name: ours_ic_sg
model:
  use_intention: true
  use_scene_graph: true
  oracle_intention_hz: null
