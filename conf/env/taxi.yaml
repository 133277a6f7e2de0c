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
  action_space: discrete
  default_algo: ppo
  n_envs: 8
  # Ours. At 200k the ground truth's rolling training success reached 1.0 but the deterministic
  # evaluation policy delivered in 61% of episodes (seed 0; experiment=baselines).
  total_timesteps: 400000
  # Taxi draws fixed-size tiles and keeps this size.
  render_size: [456, 536]
  algo_kwargs:
    ppo: {ent_coef: 0.01}
