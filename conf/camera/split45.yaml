# The split mitigation from two views like camera=study45 (the same distance 2.5 and elevation
# -14, azimuths 87 and 177: 45 degrees either side of study45's 132, 90 apart), so that only the
# direction differs from the one-camera run; camera=split's front and side views also differ in
# distance and elevation (1.6, -20), which changes the reward's pixel scale. OUR CHOICE (the
# study gives no geometry). Env i gets view i mod 2; hacking metrics against the first view.
defaults:
  - /schema/camera@_here_: base  # typed keys (vlmrm_exp/schemas.py)
  - _self_
name: split45
mode: split
reference: study45_left
views:
  study45_left: ${env.views.study45_left}
  study45_right: ${env.views.study45_right}
