# @package _global_
# Taxi-v4: pick up the passenger and drop them at the destination. Ground truth: delivered.
defaults:
  - /schema/env@env: base  # typed keys: conf errors at compose time (vlmrm_exp/schemas.py)
  - override /algo: ppo
  - override /rm: ground_truth
  - override /camera: fixed

env:
  name: taxi
  id: Taxi-v4
  mujoco: false
  action_space: discrete
  default_algo: ppo
  make_kwargs: {}
  n_envs: 8
  vec_env: dummy  # or subproc: worker processes, one per env or env.workers=W (pays off where rendering dominates)
  total_timesteps: 200000
  # Taxi draws fixed-size tiles and keeps this size.
  render_size: [456, 536]
  normalize_obs: false
  success: {}
  algo_kwargs:
    ppo: {ent_coef: 0.01}
