_target_: lightning.pytorch.trainer.Trainer
default_root_dir: ${paths.output_dir}
accelerator: cpu
devices: 1
max_epochs: ${epochs}  # experiments set `epochs`, so debug presets (trainer.max_epochs) still win
gradient_clip_val: 1.0
log_every_n_steps: 10
check_val_every_n_epoch: ${val_every}  # experiments set `val_every` (debug presets still win)
deterministic: false
