# Paper figure "ADE vs annotation frequency": the full model given ground-truth intentions seen at
# 5, 2.5, 1.67, 1.25 and 1 Hz (held constant between annotated frames), on data=synth.
#   python -m loki_exp --config-dir sweeps --config-name annotation_frequency profile=cpu
#   python -m loki_exp.results multirun/annotation_frequency --out results_out
# Runs: 5 frequencies x seeds of the profile (smoke 5, cpu 15, paper 25).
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
# The model runs at conf/model/loki.yaml's defaults; the committed runs
# (results/runs/annotation_frequency/cpu-2026-12-24-af, sweeps/README.md "Thirty-third session")
# trained on the `small` split with traffic draws 2 and 3, as the main job; the `small` split's
# runs before them are in results/superseded/small_split/annotation_frequency.
hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/annotation_frequency/${now:%Y-%m-%d_%H-%M-%S_%f}
  sweeper:
    params:
      +experiment: ours_ic_oracle
      model.oracle_intention_hz: 5.0,2.5,1.67,1.25,1.0
