# Social GAN (Gupta et al., CVPR 2018), loki_exp.models.sgan. Widths: paper §3.6 (emb 16, encoder
# 16, decoder 32) and the repo's scripts/run_traj.sh for the rest (mlp 64, bottleneck 32, noise 8
# global, D encoder 64, 2 D steps per G step, G gradient clip 1.5), k = 20 as "SGAN-20V(P)-20".
_target_: loki_exp.models.sgan.SocialGAN
pooling: true  # S-GAN-P; false = S-GAN (no pooling module)
embedding_dim: 16
encoder_h_dim: 16
decoder_h_dim: 32
encoder_h_dim_d: 64
mlp_dim: 64
bottleneck_dim: 32
noise_dim: 8
noise_mix: global  # one z per window (global) or per agent (ped)
best_k: 20  # variety loss samples
l2_weight: 1.0
d_steps: 2
g_steps: 1
clip_g: 1.5  # clipped inside the manual step (Lightning's gradient_clip_val must be off)
clip_d: 0.0
faithful: false  # true: ReLU on every MLP's last layer, variety loss on displacements summed over windows, label smoothing
vehicle_scale: 1.0  # metres per model unit of vehicles' displacements (G, D and the variety loss)
pedestrian_scale: 1.0  # and of pedestrians' (beyond the paper, which has pedestrians only)
cv_base: false  # beyond the paper: every decoded step = the constant-velocity displacement + W_hd's offset
cv_k_vehicle: 1  # displacements averaged for that base (model=cv's k)
cv_k_pedestrian: 5
variety_by_type: false  # beyond the paper: a window's vehicles and pedestrians take their own best of k (measured, left off: docs/baselines_synth.md)
