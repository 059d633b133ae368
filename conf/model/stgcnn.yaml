# Social-STGCNN (Mohamed et al., CVPR 2020), loki_exp.models.stgcnn. Paper config: one ST-GCN
# block, five TXP-CNN layers, kernel 3 (7,563 parameters at 8 -> 12 frames).
_target_: loki_exp.models.stgcnn.SocialSTGCNN
obs_len: ${data.windows.obs_len}
pred_len: ${data.windows.pred_len}
hidden: 5  # ST-GCN output channels = the 5 bivariate-Gaussian parameters
n_stgcnn: 1
n_txpcnn: 5
kernel_t: 3
graph: velocity_laplacian  # the official code's graph; position_adjacency = the paper's text
faithful: false  # true: the official code's view-reshapes, skipped TXP layer, pdf clamp
norm_per_window: false  # true: BatchNorm statistics of each window, as the original's one-window passes
vehicle_scale: 1.0  # metres per model unit of vehicles' displacements (in and out; the NLL is in units)
pedestrian_scale: 1.0  # and of pedestrians' (beyond the paper, which has pedestrians only)
cv_base: false  # beyond the paper: each step's Gaussian centred on the constant-velocity displacement
cv_k_vehicle: 1  # displacements averaged for that base (model=cv's k)
cv_k_pedestrian: 5
