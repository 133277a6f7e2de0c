# Looking at the table from the front (azimuth 180): depth runs along the world x axis.
defaults:
  - /schema/camera@_here_: base  # typed keys (vlmrm_exp/schemas.py)
  - _self_
name: front
mode: static
reference: front
views:
  front: ${env.views.front}
