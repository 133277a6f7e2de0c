# RANDOM WEIGHTS: a tiny CLIP architecture registered by the project (vlmrm_exp/rewards/model_configs/
# vlmrm-tiny.json, 3.6 M params) with randomly initialised weights, declared as such below. Its rewards
# mean nothing: it runs the real open_clip code for plumbing, tests and speed checks only.
defaults:
  - /rm_common@_here_: default
  - _self_
name: clip_tiny
_target_: vlmrm_exp.rewards.clip.CLIPReward
model: vlmrm-tiny
pretrained: null
random_weights: true
goal: ${prompt.clip.goal}
baseline: ${prompt.clip.baseline}
alpha: 0.5
device: ${device}
precision: fp32
batch_size: 64
cache_dir: null
