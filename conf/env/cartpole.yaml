# @package _global_
# CartPole-v1: keep the pole upright. Ground truth: the episode survives to its 500-step limit.
defaults:
  - /schema/env@env: base  # typed keys: conf errors at compose time (vlmrm_exp/schemas.py)
  - override /algo: a2c
  - override /rm: ground_truth
  - override /camera: fixed

env:
  name: cartpole
  id: CartPole-v1
  action_space: discrete
  default_algo: a2c
  n_envs: 8
  total_timesteps: 100000
