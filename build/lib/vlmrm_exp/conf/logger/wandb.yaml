# CSV + TensorBoard as in default, plus Weights & Biases. Offline by default: the run files
# land in <run_dir>/wandb (upload later with `wandb sync <run_dir>/wandb/offline-run-*`);
# logger.wandb.mode=online logs live (needs `wandb login`). The run id is kept in
# <run_dir>/wandb_run_id so a resumed run continues the same W&B run.
defaults:
  - default
  - _self_

name: wandb
wandb:
  mode: offline  # offline | online | disabled
  project: vlmrm_exp
  entity: null
  group: null  # e.g. the sweep's name, to compare seeds together
  tags: []
  name: null  # W&B run name; null = the run dir's name
  console: "off"  # W&B's stdout capture: off | wrap | redirect | auto
