# @package _global_
# Training recipe of the LOKI model on a CPU, included by every LOKI experiment (ours, ours_ic,
# ours_ic_sg, ours_ic_oracle). The paper gives Adam at 1e-4 with batch 32 and no schedule; that
# made 700 steps in the default 20 epochs and left the model behind constant velocity (issue 9,
# docs/loki_model_choices.md, "Agent frames"). Chosen on validation: Adam 1e-3 with a cosine decay to 0, 35
# epochs, validated at the end (the cosine schedule's last epoch was the best of every 5-epoch
# validation in three 25-epoch runs; 35 epochs validated once cost 904 s CPU against 849 s for 25
# validated 5 times, and gave 2.608 / 0.485 m against 2.671 / 0.499 m ADE on vehicles / pedestrians).
# 50 epochs (seed 42, one thread, validation; `+experiment=ours_ic_sg threads=1 epochs=50 val_every=50
# test=false`, 2026-12-20): N = 1 2.646 / 0.461 m, N = 20 1.266 / 0.265 m, vehicle intentions 72.9 %,
# against 35 epochs' 2.725 / 0.456 m, 1.281 / 0.277 m, 75.0 % in the same setting. The same seed on
# two threads gave 2.580 / 0.457 m (the thread count alone moves vehicles by 5 %), so 35 stays.
# 25 epochs at today's defaults (seeds 1 / 2, one thread, validation; results/probes/ours_ic_sg_epochs25_seed*,
# 2026-12-22): N = 1 vehicles 2.570 / 2.530 m, N = 20 1.102 / 1.068 m and pedestrians 0.278 / 0.266 m,
# against the table2_3 seeds' 2.517 / 2.546, 0.998 / 1.031 and 0.251 / 0.243 m: fewer steps do not
# undo the vehicles' gap to the training split, and cost N = 20.
# AdamW's decoupled weight decay 0.1 / 1.0 (seed 1, one thread; results/probes/ours_ic_sg_adamw_wd*,
# 2026-12-22): vehicles / pedestrians N = 1 on validation 2.533 / 0.465 and 2.537 / 0.459 m, on the
# held-out simulation 3.142 / 0.468 and 3.126 / 0.470 m, against the seed's 2.517 / 0.469 and
# 3.150 / 0.467 m: within 1 %, so the optimiser stays the paper's Adam without decay.
# 15 epochs since the training split gained traffic draw 2 (data=synth, 2,697 windows instead of 1,104,
# 2026-12-24): 85 steps an epoch, 1,275 steps against the 35 x 35 = 1,225 the recipe was chosen with.
# 10 epochs since it also holds draw 3 (4,294 windows, 135 steps an epoch, 1,350 steps); 11 epochs
# (1,485 steps) moved no figure on the held-out traffic draw by more than 1 % (results/probes/training_traffic/).
epochs: 10
val_every: 10  # N = 1 and N = 20 validation (the checkpoint choice); shortened runs validate at their last epoch
# No sanity check before fitting (Lightning's two validation batches at N = 1 and N = 20; the sweeps
# skip it too): the recipe validates once, at its end, the validation code is tested, and the check
# changes no number (every epoch and every validation reseed, callbacks.EpochSeed: a shortened run of
# this recipe on the tiny preset gave all 412 metrics identical with and without it, 2026-12-24).
trainer:
  num_sanity_val_steps: 0
system:
  lr: 1.0e-3
  scheduler:
    _target_: torch.optim.lr_scheduler.CosineAnnealingLR
    _partial_: true
    T_max: ${epochs}
