# Test-only data option: random hand-made scenes (tests/scenes.py), no reader or simulator.
_target_: loki_exp.data.datamodule.SceneDataModule
source:
  _target_: tiny_model.RandomScenes
  num_train: 16
  num_val: 4
  num_test: 4
  seed: 0
batch_size: 4
agent_radius: 20.0
road_radius: 35.0
oversample: false
num_workers: 0
windows:  # read by the real models' configs (${data.windows.obs_len}); RandomScenes makes 15 + 25 frames
  obs_len: 15
  pred_len: 25
