# The few-shot examples as the model sees them, with their labels (the study's Figure 3), and the
# exact message structure sent with every query (vlmrm_exp/analysis/few_shot.py), without any
# model: few_shot.png, few_shot_messages.json, few_shot_messages.md. Every VLM run writes the same
# files at start-up. FetchReach's examples come once per camera view, relabelled there.
#   python -m vlmrm_exp task=few_shot_preview env=cartpole
#   python -m vlmrm_exp task=few_shot_preview env=fetch_reach camera=split task.mode=relative
name: few_shot_preview
_target_: vlmrm_exp.analysis.few_shot.few_shot_preview
# absolute or relative; null = rm.mode when the rm is a VLM, else absolute.
mode: null
progress_bar: false
