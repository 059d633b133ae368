# ETH/UCY leave-one-scene-out (data=ethucy data.split={eth,hotel,univ,zara1,zara2}).
# Windowing of the S-GAN / Social-STGCNN TrajectoryDataset (src/loki_exp/data/ethucy.py): windows of
# obs_len + pred_len consecutive unique frame ids slid by `skip`; targets are the pedestrians with a
# row in all of them; windows with <= min_ped targets are dropped (the log counts every drop).
# Test windows with these defaults: eth 70, hotel 301, univ 947, zara1 602, zara2 921.
_target_: loki_exp.data.datamodule.SceneDataModule
source:
  _target_: loki_exp.data.ethucy.EthUcySource
  root: ${paths.ethucy_dir}
  split: ${data.split}
  windows: ${data.windows}
  cache_dir: ${paths.cache_dir}  # null: rebuild every run (under 1 s per split)
split: zara1
windows:  # loki_exp.data.ethucy.EthUcyWindows; obs_len and pred_len as the other datasets, read by the models
  obs_len: 8  # 3.2 s at 2.5 Hz
  pred_len: 12  # 4.8 s
  skip: 1
  min_ped: 1  # keep windows with more than this many full pedestrians (original: 1)
  context_agents: false  # true: also keep partially observed pedestrians as non-target context
batch_size: 64  # windows per batch (S-GAN paper §3.6)
eval_batch_size: 128
agent_radius: 20.0
road_radius: 35.0
oversample: false  # every window has weight 1; plain shuffling keeps epochs exact
num_workers: 0
limit_samples: null
