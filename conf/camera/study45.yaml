# The study's single camera, as we take it: its Section 5.3.3 gives no geometry, only "aligned
# precisely with the 45-degree camera viewing angle" (Figure 8). Taking FetchReach's own default
# view for it is our assumption (the same numbers as camera=fixed): azimuth 132 looks
# diagonally across the table's x and y, so depth hides a mix of both and the final offsets
# correlate x with y, as the study's Figure 8c shows (seed 0 with depth_blind, 20k steps:
# x-y -1.00, x-z 0.97, y-z -0.97; the study: x-y 0.90). Unlike camera=fixed it names the view
# and sets it as the reference, so the hacking metrics measure the corridor along its axis.
defaults:
  - /schema/camera@_here_: base  # typed keys (vlmrm_exp/schemas.py)
  - _self_
name: study45
mode: static
reference: study45
views:
  study45: ${env.views.study45}
