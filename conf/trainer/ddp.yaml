# Several GPUs (or nodes) for one run. Lightning's `ddp` re-executes `python -m loki_exp` per
# process with hydra.run.dir pointing at this run's folder; inside a Hydra multirun that breaks the
# sweep layout (Lightning#11300, hydra#2070): sweep with `launcher=slurm` and
# hydra.launcher.tasks_per_node == trainer.devices, or use trainer.strategy=ddp_spawn.
# data.batch_size counts the scenes of one optimiser step over all processes (each batches its share),
# and evaluation splits its windows without repeating any (data.datamodule.EvaluationShard).
# Several CPU cores instead of GPUs: trainer=ddp_cpu.
defaults:
  - default
  - _self_
accelerator: auto
devices: auto
num_nodes: 1
strategy: ddp_find_unused_parameters_true  # ablations (IC/SG off) leave modules unused
sync_batchnorm: false
use_distributed_sampler: true
