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
  mujoco: false
  action_space: discrete
  default_algo: a2c
  make_kwargs: {}
  n_envs: 8
  vec_env: dummy  # or subproc: worker processes, one per env or env.workers=W (pays off where rendering dominates)
  total_timesteps: 100000
  render_size: [224, 224]
  normalize_obs: false
  success: {}
  algo_kwargs: {}
