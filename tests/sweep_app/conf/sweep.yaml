# The grid of tests/sweep_app: three jobs, folders named by their overrides (as in sweeps/).
defaults:
  - _self_
  - override hydra/sweeper: resumable

x: 1
seed: 1

hydra:
  mode: MULTIRUN
  sweep:
    dir: ???
    subdir: ${hydra.job.override_dirname}
  sweeper:
    params:
      x: 1,2,3
