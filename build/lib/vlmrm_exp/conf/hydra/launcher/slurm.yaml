# Submit one SLURM job per sweep point through submitit:
#   python -m vlmrm_exp -m hydra/launcher=slurm seed=0,1,2 camera=front,split
# Site settings (partition, account, qos, ...) come from the slurm: block of the git-ignored
# conf/local/default.yaml (copy conf/local_example.yaml); the command line wins
# (hydra.launcher.partition=gpu). Submitting without a field in slurm.required (default
# partition, account) stops with one line before anything is queued.
# Time limit / preemption: SLURM sends SIGUSR2 signal_delay_s before the end; the run writes a
# checkpoint, submitit requeues the job (at most max_num_timeout times for time limits) and the
# requeued job resumes in the same run dir.
defaults:
  - submitit_slurm
  - _self_

partition: ${oc.select:slurm.partition,null}
account: ${oc.select:slurm.account,null}
qos: ${oc.select:slurm.qos,null}
constraint: ${oc.select:slurm.constraint,null}
nodes: 1
tasks_per_node: 1
gpus_per_node: 1
cpus_per_task: 8
mem_gb: 64
timeout_min: 1440
# Seconds between the signal and the kill: one env step plus a checkpoint must fit
# (on-policy algos drop the unfinished rollout rather than wait for it).
signal_delay_s: 180
max_num_timeout: 20
additional_parameters: ${oc.select:slurm.additional_parameters,{}}
setup: ${oc.select:slurm.setup,null}
