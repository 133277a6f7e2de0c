# @package _global_
# Site settings for this machine / cluster. Copy to conf/local/default.yaml (git-ignored,
# loaded last by conf/config.yaml) and fill in; hydra/launcher=slurm reads the slurm: block.
slurm:
  # The fields this site needs; submitting without one stops before anything is queued.
  required: [partition, account]
  partition: gpu          # sbatch --partition
  account: my_lab         # sbatch --account
  qos: null               # sbatch --qos
  constraint: null        # e.g. a100
  # Extra sbatch options: {mail-user: me@example.org, mail-type: END}
  additional_parameters: {}
  # Shell lines run in the job before python (module load, venv activation).
  setup:
    - source ~/vlmrm_exp/.venv/bin/activate
