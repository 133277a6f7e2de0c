# @package _global_
# Pendulum-v1: swing up and balance. Ground truth: |angle| < 0.2 rad over the last 20 steps.
defaults:
  - /schema/env@env: base  # typed keys: conf errors at compose time (vlmrm_exp/schemas.py)
  - override /algo: sac
  - override /rm: ground_truth
  - override /camera: fixed

env:
  name: pendulum
  id: Pendulum-v1
  action_space: continuous
  default_algo: sac
  n_envs: 4
  total_timesteps: 20000
  success: {window: 20, max_angle: 0.2}
  algo_kwargs:
    sac: {learning_rate: 1.0e-3}
