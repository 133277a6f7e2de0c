# RANDOM WEIGHTS: a tiny CLIP architecture registered by the project (vlmrm_exp/rewards/model_configs/
# vlmrm-tiny.json, 3.6 M params) with randomly initialised weights, declared as such below. Its rewards
# mean nothing: it runs the real open_clip code for plumbing, tests and speed checks only.
# Everything else as rm=clip (conf/rm/clip.yaml).
defaults:
  - clip
  - _self_
name: clip_tiny
model: vlmrm-tiny
pretrained: null
random_weights: true
batch_size: 64
# fp32 everywhere, so that tests compare it with fp32 references on any CPU
precision: fp32
