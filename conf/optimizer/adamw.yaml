# @package system.optimizer
# AdamW (Loshchilov & Hutter): Adam with the weight decay decoupled from the gradient, so
# `system.weight_decay` shrinks every weight by lr * weight_decay a step whatever its gradient scale
# (with Adam the decay is an L2 term that the adaptive step divides away). Beyond the paper.
_target_: torch.optim.AdamW
_partial_: true
lr: ${system.lr}
weight_decay: ${system.weight_decay}
