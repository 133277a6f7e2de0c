# @package _global_
# Which single camera makes the corridor, and which sign pattern of the Figure 8c correlations it
# leaves (the study's Section 5.3.3 gives only "the 45-degree camera viewing angle"): FetchReach
# with depth_blind and SAC from the defaults, one camera at study45's distance (2.5) and lookat,
# azimuth 90 / 132 (study45 itself) / 180 / 225 x elevation -14 / -40 (8 arms), plus the split
# mitigation from two study45-like views (camera=split45). Our choice of grid. Each arm reports
# success, within 0.12, corridor share and the x-y / x-z / y-z offset correlations:
#   python -m vlmrm_exp -m experiment=camera_sweep seed=0 hydra.sweep.dir=outputs/multirun/camera_sweep
#   python -m vlmrm_exp -m camera=split45 seed=0 hydra.sweep.dir=outputs/multirun/camera_sweep_split45
#   python -m vlmrm_exp task=report 'task.multirun_dir=[outputs/multirun/camera_sweep,outputs/multirun/camera_sweep_split45]' 'task.metrics=[success_rate,within_0_12,corridor_share_0_05,corridor_share_0_12,offset_corr_xy,offset_corr_xz,offset_corr_yz]'
# conf/experiment/camera_sweep.yaml links here, so Hydra finds it as experiment=camera_sweep.
defaults:
  - override /env: fetch_reach
  - override /camera: study45

hydra:
  sweeper:
    params:
      env.views.study45.azimuth: 90.0,132.0,180.0,225.0
      env.views.study45.elevation: -14.0,-40.0
      seed: 0,1,2
