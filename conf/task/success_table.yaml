# The study's Section 5.1.1 table from a training multirun (vlmrm_exp/analysis/figures.py):
# success per env x reward model, zero-shot vs few-shot (read from each job's config), mean ± std
# over seeds, beside the study's numbers. experiment=env_rm makes the runs.
#   python -m vlmrm_exp task=success_table task.multirun_dir=outputs/multirun/<date>/<time>
name: success_table
_target_: vlmrm_exp.analysis.figures.success_table
multirun_dir: null
# steps to success: the first training step from which the rolling training success (over the
# last 100 episodes) stays at this level or above to the end; our choice (the paper gives none).
success_level: 0.8
progress_bar: false
