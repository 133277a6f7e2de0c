# Run each sweep point as its own local process through submitit (real subprocesses, all at
# once), spreading them over this machine's GPUs:
#   python -m vlmrm_exp -m hydra/launcher=submitit_local seed=0,1,2,3
# Job n gets gpus_per_job GPUs of CUDA_VISIBLE_DEVICES (or of nvidia-smi's list), round robin;
# a VLM job's vLLM server runs data parallel over them. null: jobs see no GPU.
_target_: vlmrm_exp.launchers.LocalLauncher
gpus_per_job: null
timeout_min: 1440
cpus_per_task: null
gpus_per_node: null
tasks_per_node: 1
mem_gb: null
nodes: 1
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
name: ${hydra.job.name}
stderr_to_stdout: false
# Seconds before timeout_min that the job gets SIGUSR2 (checkpoint, requeue, resume).
signal_delay_s: 120
max_num_timeout: 3
