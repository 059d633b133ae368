# EvolveGraph (Li et al., NeurIPS 2020), loki_exp.models.evolvegraph: a REIMPLEMENTATION from the
# paper (no official code, no published ETH/UCY numbers); every choice is named in the module
# docstring. Sizes are ours, for CPU training (the unofficial NBA config, not authoritative, uses
# 6 edge types, re-encoding gap 5, Gumbel tau 0.5, 6 modes, hidden 128).
_target_: loki_exp.models.evolvegraph.EvolveGraph
obs_len: ${data.windows.obs_len}
pred_len: ${data.windows.pred_len}
hidden: 64
edge_types: 4  # L, type 0 = no edge
modes: 6  # Gaussian-mixture components
reencode_every: 5  # tau: dynamic re-encoding gap (predicted steps)
gumbel_tau: 0.5
hard_train: true  # straight-through one-hot Gumbel samples in training too (test is always hard)
no_edge_prior: 0.5  # sparsity prior of the edge-type KL
kl_weight: 0.1  # at 1 the KL kept the edge samples near the prior and overfitting one batch noisier
best_mode_weight: 1.0  # winner-takes-all ADE of the best component (our addition, see docstring)
input_scale: 5.0  # metres per model unit (LOKI-format vehicles)
pedestrian_input_scale: null  # pedestrians' own unit (null: input_scale)
cv_k_vehicle: 1  # the rollout starts from the constant-velocity reference's displacement: the mean
cv_k_pedestrian: 1  # of the last k observed ones (1: the last one), per agent type
dynamic: true  # false: static graph only
static_steps: 2000  # double-stage training: static graph for this many optimisation steps first
num_agent_types: 2  # vehicle, pedestrian
