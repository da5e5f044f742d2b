# submitit's local executor: the same job submission path as slurm.yaml, run as processes on this machine
# (all jobs of a sweep start at once), for trying a cluster sweep before submitting it:
#   python -m magaisil.train --multirun hydra/launcher=local seed=0,1
defaults:
  - submitit_local

timeout_min: 60       # wall-clock limit per job in minutes
cpus_per_task: 1      # cores per job; keep jobs x cores within the machine (and set torch_threads to match)
mem_gb: 4             # memory per job in GB
gpus_per_node: 0      # GPUs per job; 1 with device=cuda
