# The study's Figure 5 from training multiruns (vlmrm_exp/analysis/figures.py): ground-truth
# success, ground-truth return and reward-model return against steps, one line per group of
# runs (their overrides other than the seed), mean ± std over seeds. Reads each job's
# training_curve.json (written by every training run).
#   python -m vlmrm_exp -m env=cartpole rm=ground_truth,qwen25vl few_shot=none,'$\{env\}' seed=0,1,2
#   python -m vlmrm_exp task=training_curves task.multirun_dir=outputs/multirun/<date>/<time>
name: training_curves
_target_: vlmrm_exp.analysis.figures.training_curves
multirun_dir: null
seed_key: seed
progress_bar: false
