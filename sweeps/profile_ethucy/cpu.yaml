# @package hydra.sweeper.params
# Profile `cpu` of the ETH/UCY sweep: all five splits, one seed, each experiment's `cpu` schedule
# (conf/experiment/*_ethucy.yaml `schedules.cpu`: what docs/baselines_ethucy.md ran).
seed: "1"
schedule: cpu
