# @package system.optimizer
# Adam (the paper's optimiser, supplement §C). Every value reads system.*, so `system.lr=...` on the
# command line or in an experiment is what the optimiser gets; called once per optimizer group.
_target_: torch.optim.Adam
_partial_: true
lr: ${system.lr}
weight_decay: ${system.weight_decay}
