# The study's mitigation (its Section 5.3.3: "we simply allocated half of our parallelized
# environments to use a side view and half to use a front view"): env i gets view i mod 2. The
# front and side geometry (env.views) is ours. Hacking metrics are measured against the front camera.
defaults:
  - /schema/camera@_here_: base  # typed keys (vlmrm_exp/schemas.py)
  - _self_
name: split
mode: split
reference: front
views:
  front: ${env.views.front}
  side: ${env.views.side}
