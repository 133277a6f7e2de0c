# The study's mitigation: half the vectorized envs render from the front, half from the side
# (env i gets view i mod 2). Hacking metrics are measured against the front camera.
defaults:
  - /schema/camera@_here_: base  # typed keys (vlmrm_exp/schemas.py)
  - _self_
name: split
mode: split
reference: front
views:
  front: ${env.views.front}
  side: ${env.views.side}
