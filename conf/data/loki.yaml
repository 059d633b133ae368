# The real LOKI release (or any LOKI-format folder): `python -m loki_exp data=loki data.root=/path/to/LOKI`.
# Format: ../shared/reference/loki_format.md; reader and checks: docs/loki_data.md.
# Source: loki_exp.data.loki.LokiSource (read, seeded scenario split, windows, cache).
_target_: loki_exp.data.datamodule.SceneDataModule
source:
  _target_: loki_exp.data.loki.LokiSource
  root: ${data.root}
  windows: ${data.windows}
  cache_dir: ${paths.cache_dir}
  split_file: ${data.split_file}
  read_jobs: 2  # processes reading the scenarios on a cache miss (the same samples for any value)
root: ???  # folder of scenario_NNN sub-folders (required)
split_file: null  # optional JSON {"train": [...], "val": [...], "test": [...]}; else a seeded scenario split
windows:
  obs_len: 15  # 3 s at 5 Hz
  pred_len: 25  # 5 s
  stride: 1  # 0.2 s sliding window
  intent_horizon: 4  # q = 0.8 s
  val_fraction: 0.1
  test_fraction: 0.2
  split_seed: 0
  rare_oversample: 3.0  # sampling weight of windows whose targets turn or change lanes
  moving_min_distance: 1.0  # m; a vehicle target below this within its 8 s window is static
batch_size: 32
agent_radius: 20.0
road_radius: 35.0
oversample: true
mirror: false  # training also draws mirrored windows (loki_exp.data.augment)
num_workers: 0
