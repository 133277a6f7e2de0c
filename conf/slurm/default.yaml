# SLURM site settings, read by hydra/launcher=slurm (conf/hydra/launcher/slurm.yaml). Set them
# on the command line (slurm.partition=gpu slurm.account=my_lab) or once per site in the
# git-ignored conf/local/default.yaml (copy conf/local_example.yaml); the command line wins.

# The fields this site needs; submitting without one stops before anything is queued.
required: [partition, account]
partition: null          # sbatch --partition
account: null            # sbatch --account
qos: null                # sbatch --qos
constraint: null         # sbatch --constraint, e.g. a100
# Extra sbatch options: {mail-user: me@example.org, mail-type: END}
additional_parameters: {}
# Shell lines run in the job before python (module load, venv activation).
setup: null
