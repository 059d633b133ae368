# @package system.optimizer
# Plain SGD (Social-STGCNN's train.sh: no momentum). lr and weight decay read system.*, so an
# experiment sets its default through `system.lr` and the command line still wins.
_target_: torch.optim.SGD
_partial_: true
lr: ${system.lr}
momentum: ${system.momentum}
weight_decay: ${system.weight_decay}
