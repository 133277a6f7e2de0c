name: default
# SB3's logger outputs, written into <run_dir>/logs and continued on resume
# (stdout stays concise: the progress bar).
formats: [csv, tensorboard]
# Weights & Biases: off here; logger=wandb turns it on (offline unless logger.wandb.mode=online).
wandb: null
