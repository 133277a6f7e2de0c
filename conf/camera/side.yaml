# Looking at the table from the side (azimuth 90): depth runs along the world y axis.
defaults:
  - /schema/camera@_here_: base  # typed keys (vlmrm_exp/schemas.py)
  - _self_
name: side
mode: static
reference: side
views:
  side: ${env.views.side}
