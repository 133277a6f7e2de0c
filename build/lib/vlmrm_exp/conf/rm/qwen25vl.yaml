# Qwen2.5-VL 32B, the study's model (CartPole, the FetchReach probes).
# Served by vLLM by default (rm.backend=transformers runs it in-process); weights come from the
# HF hub cache or a local path (rm.model=/path/to/dir).
defaults:
  - /rm_common@_here_: default
  - /vlm_common@_here_: default
  - _self_
name: qwen25vl
model: Qwen/Qwen2.5-VL-32B-Instruct
