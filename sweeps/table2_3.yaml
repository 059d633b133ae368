# Paper Tables 2 (N = 1) and 3 (N = 20), and the intention figures (accuracy vs horizon, confusion
# matrices, read from the ours_ic_sg runs): every method and the LOKI ablations on data=synth, plus
# the constant-velocity / action-persistence reference `cv` (no training), a named row of every table.
#   python -m loki_exp --config-dir sweeps --config-name table2_3 profile=cpu   # smoke | cpu | paper
#   python -m loki_exp.results multirun/table2_3 --out results_out
# Runs: 8 experiments x seeds of the profile (smoke 8, cpu 24, paper 40).
defaults:
  - config
  - _self_
  - profile: cpu
  - override hydra/sweeper: resumable  # resume=true skips finished jobs; failures named at the end

# One torch thread per job: the profiles' costs (sweeps/README.md) are for two jobs side by side on
# two cores (launcher=joblib, or two sweeps at once), where threads=auto could not see the other.
threads: 1
# No sanity check before fitting (the validation code is the main job's, and every job still
# validates at its end): it cost each LOKI job 13 s of CPU (two validation batches at N = 1 and
# N = 20) and changes no number (every epoch and every validation reseed, callbacks.EpochSeed).
trainer:
  num_sanity_val_steps: 0
# The committed rows (results/runs/table2_3/cpu-2026-12-24b: every method, seeds 1-3) are at the
# current defaults and training split (the `small` preset's with traffic draws 2 and 3, 2026-12-24);
# the rows of the `small` split alone are kept in results/superseded/small_split/table2_3/.

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/table2_3/${now:%Y-%m-%d_%H-%M-%S_%f}
  sweeper:
    params:
      +experiment: cv,sgan,stgcnn,evolvegraph,pecnet,ours,ours_ic,ours_ic_sg
