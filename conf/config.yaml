# Primary config of `python -m loki_exp`. `experiment` is deliberately NOT in the defaults list:
# `+experiment=NAME` appends it after _self_, so the experiment's values win (DESIGN.md).
defaults:
  - data: synth
  - model: loki
  - optimizer: adam  # conf/optimizer/: adam | sgd, placed at system.optimizer, values from system.*
  - trainer: default
  - logger: tensorboard
  - callbacks: default
  - paths: default
  - hydra: default
  - _self_
  # After _self_ so that they beat the values below. `+experiment=` is appended after them, so an
  # experiment file must not set the keys debug presets change (trainer.max_epochs, trainer.limit_*,
  # data.batch_size on synth); it sets `epochs` instead.
  - debug: null
  - launcher: null

experiment_name: ${hydra:runtime.choices.model}
seed: 42
# Training length. Experiments and sweeps set `epochs`, never trainer.max_epochs: debug presets set
# trainer.max_epochs and must win over an experiment, which Hydra applies after them.
epochs: 20
# Validation (N = 1 and N = 20: the checkpoint choice) every `val_every` epochs; keep `epochs` a multiple.
val_every: 1
# Experiments that define `schedules:` (the ETH/UCY baselines) take their epochs (and what else the
# schedule changes) from `schedules.<schedule>`: `paper` = the published schedule, `cpu` = what one
# core of a 2-core machine allows in under an hour per split (docs/baselines_ethucy.md).
schedule: paper
# torch intra-op threads of a run: auto = the usable cores shared among the launcher's side-by-side
# jobs, less those other processes keep busy (their CPU use over 0.5 s at start); OMP_NUM_THREADS set in the
# environment wins; a number forces it; null leaves torch's default (one per core). Two threads train
# LOKI 1.37 x faster than one on an idle 2-core machine, several times slower with the other core
# busy (loki_exp.runtime). The sweeps fix 1: they are sized for two jobs side by side.
threads: auto
# glibc's allocator keeps freed blocks up to this many MB for reuse instead of unmapping them (null:
# glibc's defaults). Saves most of a run's page faults and system time; numbers unchanged
# (loki_exp.runtime).
allocator_cache_mb: 1024
train: true
test: true
ckpt_path: null  # resume: a checkpoint path, or "last" to continue this run folder's last.ckpt

# The metric checkpoints, plateau schedulers and sweepers optimise (returned by the entry point).
optimized_metric: val/N20/minADE/all

system:  # loki_exp.system.ForecastSystem (the model is passed in by the entry point)
  lr: 1.0e-4  # paper supplement §C: Adam, 1e-4, batch 32 scenes
  weight_decay: 0.0
  momentum: 0.0  # read by optimizer=sgd
  # optimizer: from the `optimizer` group (conf/optimizer/), called once per model.optimizer_groups() entry
  scheduler: null  # e.g. {_target_: torch.optim.lr_scheduler.StepLR, _partial_: true, step_size: 10}
  scheduler_monitor: ${optimized_metric}
  num_samples: [1, 20]  # N of the paper's Tables 2 and 3
  protocol: per_agent  # best-of-N: per_agent | joint | endpoint (PECNet); named in every table
  extra_protocols: [per_agent, joint, endpoint]  # also logged as minADE_<protocol> (the primary too)
