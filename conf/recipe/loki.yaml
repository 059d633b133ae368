# @package _global_
# Training recipe of the LOKI model on a CPU, included by every LOKI experiment (ours, ours_ic,
# ours_ic_sg, ours_ic_oracle). The paper gives Adam at 1e-4 with batch 32 and no schedule; that
# made 700 steps in the default 20 epochs and left the model behind constant velocity (issue 9,
# loki_exp.models.loki docstring). Chosen on validation: Adam 1e-3 with a cosine decay to 0.
epochs: 25
val_every: 5  # N = 1 and N = 20 validation (the checkpoint choice) every 5th epoch (25 is a multiple)
system:
  lr: 1.0e-3
  scheduler:
    _target_: torch.optim.lr_scheduler.CosineAnnealingLR
    _partial_: true
    T_max: ${epochs}
