# Run each sweep point as its own local process through submitit (real subprocesses, all at
# once), e.g. four seeds over a 4-GPU machine, one GPU each:
#   python -m vlmrm_exp -m hydra/launcher=local hydra.launcher.gpus_per_node=4 seed=0,1,2,3
# gpus_per_node: the GPUs the jobs share (submitit's default, null, hides every GPU). Each job
# gets hydra.callbacks.gpu_split.per_job of them (default 1), round robin; a VLM job's vLLM
# server runs data parallel over its share (gpu_split.per_job=2 for two each).
defaults:
  - submitit_local
  - _self_

timeout_min: 1440
gpus_per_node: null
