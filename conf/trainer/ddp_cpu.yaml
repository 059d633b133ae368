# One run on several CPU cores by data parallelism: `devices` processes of one torch thread each
# (Lightning gives each cores // devices threads unless OMP_NUM_THREADS is set), each computing half
# the step's scenes (data.batch_size counts the step's scenes over all processes), gradients averaged
# over gloo. A LOKI step is ~15,000 small aten calls that a second thread cannot split; a second
# process takes half of them (benchmarks/two_cores.py, README "Speed"). `ddp_spawn` because Lightning's
# `ddp` re-executes the command, which breaks Hydra's run and sweep folders (trainer/ddp.yaml).
# A run's numbers differ from a one-process run's (other random streams per process, and the step's
# loss is the mean of the processes' means): compare runs made the same way.
defaults:
  - default
  - _self_
accelerator: cpu
devices: 2
num_nodes: 1
strategy: ddp_spawn_find_unused_parameters_true  # ablations (IC/SG off) leave modules unused
use_distributed_sampler: true
