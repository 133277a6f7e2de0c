# Submit one SLURM job per sweep point through submitit:
#   python -m vlmrm_exp -m hydra/launcher=slurm seed=0,1,2 camera=front,split
# Site settings (partition, account, qos, ...) come from the git-ignored conf/local/default.yaml
# (copy conf/local_example.yaml); the command line wins (hydra.launcher.partition=gpu).
# Preemption / time limit: SLURM sends SIGUSR2 signal_delay_s before the end; the run writes a
# checkpoint, submitit requeues the job (at most max_num_timeout times for time limits) and the
# requeued job resumes in the same run dir.
_target_: vlmrm_exp.launchers.SlurmLauncher
# Refuse to submit when one of these is unset (one line, exit 2); [] for sites that need none.
required_site_fields: [partition, account]
partition: ${oc.select:slurm.partition,null}
account: ${oc.select:slurm.account,null}
qos: ${oc.select:slurm.qos,null}
constraint: ${oc.select:slurm.constraint,null}
exclude: null
comment: null
gres: null
nodes: 1
tasks_per_node: 1
gpus_per_node: 1
gpus_per_task: null
cpus_per_task: 8
cpus_per_gpu: null
mem_gb: 64
mem_per_gpu: null
mem_per_cpu: null
timeout_min: 1440
# Seconds between the signal and the kill: long enough for one env step plus a checkpoint
# (on-policy algos drop the unfinished rollout, so no wait for it).
signal_delay_s: 180
# Requeues after a time limit (preemptions requeue without limit).
max_num_timeout: 20
array_parallelism: 256
additional_parameters: ${oc.select:slurm.additional_parameters,{}}
setup: ${oc.select:slurm.setup,null}
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
name: ${hydra.job.name}
stderr_to_stdout: false
