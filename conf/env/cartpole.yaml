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
  # Ours: rl-baselines3-zoo's budget for A2C on CartPole-v1. At 100k the ground truth left A2C
  # (lr 5e-4) at 0% success (seed 0: returns peaked near 270 and fell back; experiment=baselines).
  total_timesteps: 500000
