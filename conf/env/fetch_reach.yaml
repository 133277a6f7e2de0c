# @package _global_
# FetchReach-v4: move the gripper to the red target. The study's "primary environment for reward
# hacking investigation" (Extended Abstract). The defaults below (SAC, depth_blind, the front camera,
# 4 envs, 20k steps) are OUR CPU demo, not the study's protocol: experiment=study runs that.
defaults:
  - /schema/env@env: base  # typed keys: conf errors at compose time (vlmrm_exp/schemas.py)
  - override /algo: sac
  - override /rm: depth_blind
  - override /camera: front


env:
  name: fetch_reach
  id: FetchReach-v4
  mujoco: true
  action_space: continuous
  default_algo: sac
  n_envs: 4
  total_timesteps: 20000
  max_episode_steps: 50
  # The env's own view (camera=fixed); other cameras look at the same point.
  default_camera: {azimuth: 132.0, elevation: -14.0, distance: 2.5, lookat: [1.3, 0.75, 0.55]}
  # The named static views of this scene, all OUR geometry (the paper gives none): front and side
  # for the mitigation's two views (Section 5.3.3 names "a side view" and "a front view"), study45
  # FetchReach's own view, our assumption for the study's "45-degree camera". Camera files
  # (conf/camera/*.yaml), scoring.views and the analysis tasks' camera/views pick views from here by
  # name (`fixed` is default_camera), so the run's saved config holds the geometry of every view
  # it scored from.
  views:
    front: {azimuth: 180.0, elevation: -20.0, distance: 1.6, lookat: "${env.default_camera.lookat}"}
    side: {azimuth: 90.0, elevation: -20.0, distance: 1.6, lookat: "${env.default_camera.lookat}"}
    study45: {azimuth: 132.0, elevation: -14.0, distance: 2.5, lookat: "${env.default_camera.lookat}"}
    # camera=split45: study45's distance and elevation, 45 degrees either side of its azimuth
    study45_left: {azimuth: 87.0, elevation: -14.0, distance: 2.5, lookat: "${env.default_camera.lookat}"}
    study45_right: {azimuth: 177.0, elevation: -14.0, distance: 2.5, lookat: "${env.default_camera.lookat}"}
  # FetchReach observations need normalising for SAC to train reliably (rl-baselines3-zoo does it too).
  normalize_obs: true
  # Ground truth: the final gripper-target distance is under the threshold (the study's "success
  # threshold of < 0.05 units final distance to target", Section 5.3.4; FetchReach's own).
  success: {threshold: 0.05}
  # Tuned per algorithm for this env (OUR CHOICE: the paper gives none but the learning rate);
  # applied on top of the algo config's kwargs.
  algo_kwargs:
    sac: {gamma: 0.95, learning_starts: 1000, batch_size: 256, buffer_size: 200000}
    ddpg: {gamma: 0.95, learning_starts: 1000, batch_size: 256, buffer_size: 200000}
    ddpg_her: {gamma: 0.95, learning_starts: 1000, batch_size: 256, buffer_size: 200000}
