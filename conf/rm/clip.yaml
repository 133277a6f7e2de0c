# CLIP reward (Rocamonde et al. 2024; the study's Section 3.1.1): the cosine similarity between the
# frame's and the goal prompt's embeddings (alpha=0), or goal-baseline regularisation (alpha > 0).
# The study's model: "CLIP ViT-H-14" (Section 4.1); the LAION-2B weights are our choice (the paper
# names no checkpoint). Weights come from the Hugging Face hub cache
# (filled on first use on a machine with network) or a local file: rm.pretrained=/path/to/weights.bin.
name: clip
_target_: vlmrm_exp.rewards.clip.CLIPReward
model: ViT-H-14
pretrained: laion2b_s32b_b79k
random_weights: false
# Prompts come from the env's prompt file (conf/prompt/<env>.yaml); override rm.goal=... to try one.
goal: ${prompt.clip.goal}
baseline: ${prompt.clip.baseline}
# 0 = cosine similarity, 1 = only the component along baseline -> goal. The study found 0.25-0.5 best on CartPole.
alpha: 0.5
# auto = cuda when present. precision: auto = bf16 autocast around the encoders on CUDA and on CPUs
# with bf16 units (amx_bf16/avx512_bf16), fp32 elsewhere; fp32 or bf16 force one.
device: ${device}
precision: auto
# Frames per forward pass; keep >= n_envs so each training step is one forward.
batch_size: 32
# Where the HF hub cache lives (null = HF_HOME / ~/.cache/huggingface).
cache_dir: null
# Frame-embedding store: keep each frame's image embedding on disk under this directory (absolute,
# or relative to where the run starts, e.g. outputs/embedding_store), keyed by the frame's bytes and
# by everything the embedding depends on (model, weights, precision as resolved, preprocessing,
# render size), so the jobs of a prompt or alpha search (task=landscape) encode each frame once
# and later jobs only prompts not yet stored; a job that finds everything stored builds no model.
# Safe for concurrent jobs; null = off. It changes no reward; in training it stores every frame
# seen (~4 KB each for ViT-H-14).
embedding_store: null
# The model's facts (rm.card; task=plan reads them): open_clip's ViT-H-14 config (model_configs/
# ViT-H-14.json) built on the meta device: 986,109,441 parameters, 632,076,800 of them the image
# tower; the laion2b_s32b_b79k checkpoint is float32 (3.9 GB).
card:
  params_b: 0.986
  dtype: float32
  vision_params_b: 0.632
  vision_layers: 32
  vision_width: 1280
  image: {processor: clip, size: 224, patch: 14}
