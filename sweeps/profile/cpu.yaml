# @package hydra.sweeper.params
# Profile `cpu` of the synth sweeps: default `small` preset, three seeds, and each experiment's own
# recipe (the LOKI recipe's 35 epochs, the baselines' synth schedules in conf/experiment/), i.e.
# the runs the README's main job makes. No `epochs` here: a shorter schedule would score the LOKI
# rows on a model the main job does not train (sweeps/README.md gives the measured cost).
seed: 1,2,3
