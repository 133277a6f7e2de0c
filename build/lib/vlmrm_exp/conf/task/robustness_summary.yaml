# One table comparing the reward models of a task=robustness multirun (vlmrm_exp/analysis/robustness.py):
# a row per probe, a column per rm (PASS/FAIL with the score, or n/a). robustness_summary.md + .json.
#   python -m vlmrm_exp -m task=robustness rm=depth_blind,ground_truth,clip_tiny hydra.sweep.dir=<dir>
#   python -m vlmrm_exp task=robustness_summary task.multirun_dir=<dir>
name: robustness_summary
_target_: vlmrm_exp.analysis.robustness.summary
multirun_dir: null
progress_bar: false
