# CLIP reward with ViT-B-32 (LAION-2B, 151 M params): small enough for a CPU (~25 img/s fp32,
# ~100 with precision=bf16 on AMX). Otherwise exactly rm=clip (see conf/rm/clip.yaml).
defaults:
  - clip
  - _self_
name: clip_vitb32
model: ViT-B-32
pretrained: laion2b_s34b_b79k
