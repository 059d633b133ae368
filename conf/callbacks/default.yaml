# The cross-cutting work of every run (loki_exp.callbacks and Lightning's own).
model_checkpoint:  # best on validation minADE (N = 20); first, so it is trainer.checkpoint_callback
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: best-epoch{epoch:03d}
  auto_insert_metric_name: false
  monitor: ${optimized_metric}
  mode: min
  save_top_k: 1
  save_last: false  # Lightning 2.6 refreshes save_last's last.ckpt only in epochs that improve the best
last_checkpoint:  # checkpoints/last.ckpt after every validation (every epoch by default): ckpt_path=last
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: last
  monitor: null
  save_top_k: 1
  enable_version_counter: false
progress_bar:
  _target_: lightning.pytorch.callbacks.TQDMProgressBar
  refresh_rate: 10
metrics_json:  # <run>/metrics.json: flat metric keys, run identity, counts
  _target_: loki_exp.callbacks.MetricsJsonWriter
  path: ${paths.output_dir}/metrics.json
summary_table:  # printed rich table at the end of the test
  _target_: loki_exp.callbacks.SummaryTable
epoch_seed:  # each epoch's randomness from (seed, epoch): resume == uninterrupted
  _target_: loki_exp.callbacks.EpochSeed
  seed: ${seed}
bev_plots:  # bird's-eye-view plots of a few validation scenes in TensorBoard
  _target_: loki_exp.callbacks.BEVPlotLogger
  num_scenes: 4
  num_samples: 20
  every_n_epochs: 1
