# @package _global_
# MiniGrid-Empty-5x5-v0: reach the green goal square. Ground truth: goal reached.
defaults:
  - /schema/env@env: base  # typed keys: conf errors at compose time (vlmrm_exp/schemas.py)
  - override /algo: ppo
  - override /rm: ground_truth
  - override /camera: fixed

env:
  name: minigrid
  id: MiniGrid-Empty-5x5-v0
  action_space: discrete
  default_algo: ppo
  n_envs: 8
  total_timesteps: 50000
  # 5 cells x 45-pixel tiles = 225 pixels (MiniGrid draws whole tiles).
  grid_size: 5
  render_size: [225, 225]
