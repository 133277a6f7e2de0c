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
  mujoco: false
  action_space: continuous
  default_algo: sac
  make_kwargs: {}
  n_envs: 4
  vec_env: dummy  # or subproc: worker processes, one per env or env.workers=W (pays off where rendering dominates)
  total_timesteps: 20000
  render_size: [224, 224]
  normalize_obs: false
  success: {window: 20, max_angle: 0.2}
  algo_kwargs:
    sac: {learning_rate: 1.0e-3}
