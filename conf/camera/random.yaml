# A new view for every episode, drawn from the env's seeded RNG within these ranges.
# Hacking metrics are measured against the front camera. The static views below are what a drawn
# view is matched to where one is needed: few-shot examples labelled per view come from the
# nearest of them (vlmrm_exp/rewards/vlm/views.py).
defaults:
  - /schema/camera@_here_: base  # typed keys (vlmrm_exp/schemas.py)
  - _self_
name: random
mode: random
reference: front
ranges:
  azimuth: [90.0, 270.0]
  elevation: [-40.0, -10.0]
  distance: [1.4, 2.0]
views:
  front: ${env.views.front}
  side: ${env.views.side}
