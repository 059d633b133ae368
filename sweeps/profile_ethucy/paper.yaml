# @package hydra.sweeper.params
# Profile `paper` of the ETH/UCY sweep: every split, three seeds, each experiment's published
# schedule (`schedules.paper` of each experiment: 300 passes = 200 original epochs for S-GAN,
# 250 epochs for Social-STGCNN, 650 for PECNet, 120 for EvolveGraph).
seed: 1,2,3
