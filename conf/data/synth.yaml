# The embedded default: the SUMO-generated LOKI-format benchmark (generated on first use, cached).
_target_: loki_exp.data.datamodule.SceneDataModule
source:
  _target_: loki_exp.data.sumo.source.SynthSource
  preset: small  # tiny | small | loki (docs/synth_benchmark.md)
  seed: 0
  cache_dir: ${paths.cache_dir}  # generated once into ${paths.cache_dir}/synth/<preset>-seed<seed>/
  windows: ${data.windows}
  jobs: 1  # networks simulated in parallel on first use (same bytes for any value)
  read_jobs: 2  # processes reading the generated scenarios on a cache miss (the same samples for any value)
  extra_train_seeds: []  # more simulations of the preset, every scenario trained on (val / test stay seed's)
  # Traffic draws on seed's own networks whose every scenario joins the training split (val / test stay
  # seed's). The small preset's 45 training scenarios are too few for a rule that carries over to fresh
  # traffic (LOKI main job on the training split 0.59x the constant-velocity reference for vehicles, on a
  # traffic draw 0.92x). Draw 2 from 2026-12-24's morning (2.4x the training windows, the same number of steps):
  # the draw 0.85x; draws 2 and 3 since that day's noon (3.9x, 4,294 windows): 0.81x, pedestrians' N = 20
  # 3.6 % worse (docs/loki_model_choices.md, "Training traffic").
  # Draw 1 is the `evaluate --stage heldout_traffic` split: never train on it.
  extra_train_traffic_seeds: [2, 3]
  traffic_seed: null  # read a traffic draw on seed's networks instead of seed's scenarios (evaluate --stage heldout_traffic)
windows:
  obs_len: 15  # 3 s at 5 Hz
  pred_len: 25  # 5 s
  stride: 1  # 0.2 s sliding window
  intent_horizon: 4  # q = 0.8 s
  val_fraction: 0.1
  test_fraction: 0.2
  split_seed: 0
batch_size: 32
agent_radius: 20.0
road_radius: 35.0
oversample: true
mirror: false  # training also draws mirrored windows (loki_exp.data.augment)
num_workers: 0
