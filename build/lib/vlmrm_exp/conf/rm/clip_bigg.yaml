# CLIP reward with ViT-bigG-14 (LAION-2B): the only size that learned humanoid poses in Rocamonde
# et al. (2024). 2.5 B params: a GPU in practice. Otherwise exactly rm=clip (see conf/rm/clip.yaml).
defaults:
  - /rm_common@_here_: default
  - _self_
name: clip_bigg
_target_: vlmrm_exp.rewards.clip.CLIPReward
model: ViT-bigG-14
pretrained: laion2b_s39b_b160k
random_weights: false
# Prompts come from the env's prompt file (conf/prompt/<env>.yaml); override rm.goal=... to try one.
goal: ${prompt.clip.goal}
baseline: ${prompt.clip.baseline}
# 0 = cosine similarity, 1 = only the component along baseline -> goal. The study found 0.25-0.5 best on CartPole.
alpha: 0.5
# auto = cuda when present; bf16 = autocast around the encoders (on AMX CPUs several times faster than fp32).
device: ${device}
precision: fp32
# Frames per forward pass; keep >= n_envs so each training step is one forward.
batch_size: 32
# Where the HF hub cache lives (null = HF_HOME / ~/.cache/huggingface).
cache_dir: null
