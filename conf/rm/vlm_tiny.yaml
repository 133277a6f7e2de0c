# RANDOM WEIGHTS: a tiny random-weight Qwen2.5-VL built offline at start-up (seconds, <5 MB),
# for plumbing, tests and speed. It answers nonsense: never report results trained with it.
defaults:
  - /rm_common@_here_: default
  - /vlm_common@_here_: default
  - _self_
name: vlm_tiny
model: null
# Declares the random weights; the model refuses to build a tiny model without it.
random_weights: true
# The family to build: qwen25_vl, qwen2_vl (the one the CPU vLLM server serves) or gemma3.
tiny: qwen25_vl
# Built once into this dir (null: <repo>/outputs/tiny_models).
tiny_dir: null
backend: transformers
transformers:
  dtype: float32
