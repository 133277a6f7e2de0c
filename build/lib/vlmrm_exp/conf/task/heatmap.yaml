# MiniGrid reward heatmap without training (vlmrm_exp/analysis/landscape.py; the study's Figure 6):
# the agent on every cell it can stand on, in each of the 4 directions, scored by the run's reward
# model; one panel per direction (heatmap.json + .png). The study saw CLIP nearly flat (0.53-0.58).
#   python -m vlmrm_exp task=heatmap env=minigrid rm=clip
name: heatmap
_target_: vlmrm_exp.analysis.landscape.heatmap
progress_bar: false
