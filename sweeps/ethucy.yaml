# ETH/UCY baseline table: our reimplementations on the five leave-one-scene-out splits, printed
# next to the published numbers (reference/baselines.md §1), each with its best-of-20 protocol.
#   python -m loki_exp --config-dir sweeps --config-name ethucy profile_ethucy=cpu   # smoke | cpu | paper
#   python -m loki_exp.results multirun/ethucy --out results_out
# Runs: 4 methods and the constant-velocity reference x 5 splits x seeds (smoke 5, cpu 25, paper 75).
defaults:
  - config
  - _self_
  - profile_ethucy: cpu
  - override hydra/sweeper: resumable  # resume=true skips finished jobs; failures named at the end

# One torch thread per job: the profiles' costs (sweeps/README.md) are for two jobs side by side on
# two cores (launcher=joblib, or two sweeps at once), where threads=auto could not see the other.
threads: 1

hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/ethucy/${now:%Y-%m-%d_%H-%M-%S_%f}
  sweeper:
    params:
      +experiment: sgan_ethucy,stgcnn_ethucy,pecnet_ethucy,evolvegraph_ethucy,cv_ethucy
      data.split: eth,hotel,univ,zara1,zara2
