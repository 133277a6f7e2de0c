# The env's own default view (FetchReach: distance 2.5, azimuth 132, elevation -14).
# The only camera option for envs without MuJoCo.
defaults:
  - /schema/camera@_here_: base  # typed keys (vlmrm_exp/schemas.py)
  - _self_
name: fixed
mode: static
# No views listed: every env renders from its reference view, the env's own (env.default_camera).
reference: fixed
