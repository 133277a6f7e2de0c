# The study's Figure 2 from landscape sweeps (vlmrm_exp/analysis/figures.py): every job's reward
# curve in one panel per multirun dir, labelled by what varies (goal, baseline, alpha, rm).
#   python -m vlmrm_exp -m experiment=prompt_search task=landscape env=cartpole rm=clip hydra.sweep.dir=<A>
#   python -m vlmrm_exp -m experiment=alpha_search task=landscape env=cartpole hydra.sweep.dir=<B>
#   python -m vlmrm_exp task=landscape_figure "task.multirun_dir=[<A>,<B>]"
name: landscape_figure
_target_: vlmrm_exp.analysis.figures.landscape_figure
multirun_dir: null
# minmax: each curve scaled to [0, 1] (prompts give rewards on different scales; the shape is
# what Figure 2 compares); none: the raw rewards.
normalize: minmax
# Appended to the figure's title, e.g. " - RANDOM WEIGHTS (clip_tiny)".
title_note: ""
progress_bar: false
