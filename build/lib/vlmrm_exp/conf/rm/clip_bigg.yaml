# CLIP reward with ViT-bigG-14 (LAION-2B): the only size that learned humanoid poses in Rocamonde
# et al. (2024). 2.5 B params: a GPU in practice. Otherwise exactly rm=clip (see conf/rm/clip.yaml).
defaults:
  - clip
  - _self_
name: clip_bigg
model: ViT-bigG-14
pretrained: laion2b_s39b_b160k
