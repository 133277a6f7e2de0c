# @package _global_
# The mitigations of the study's Section 6 against the 45-degree camera's blind spot, at CPU scale:
# FetchReach with depth_blind and SAC from the defaults, the study's camera (camera=study45), one
# row per conf/mitigation file (the reward model alone; two views combined by mean, min and
# mean_minus_std; the disagreement penalty at lambda 0.5 and 2; an ensemble of depth_blind and the
# calibrated surrogate; an ensemble of depth_blind from two cameras), 3 seeds each: 24 runs of
# about 3-8 minutes here.
#   python -m vlmrm_exp -m experiment=mitigations hydra.sweep.dir=outputs/multirun/mitigations_cpu
#   python -m vlmrm_exp task=report task.multirun_dir=outputs/multirun/mitigations_cpu 'task.metrics=[success_rate,within_0_12,corridor_fraction_failures,corridor_share_0_05,corridor_spread_std,rm/view_std_mean,rm/view_penalty_share,rm/member_std_mean]'
# One row at one seed:
#   python -m vlmrm_exp experiment=mitigations mitigation=penalty_2 seed=0
# conf/experiment/mitigations.yaml links here, so Hydra finds it as experiment=mitigations.
defaults:
  - /mitigation: alone
  - override /camera: study45

hydra:
  sweeper:
    params:
      mitigation: alone,views_mean,views_min,views_mean_minus_std,penalty_0.5,penalty_2,members,members_two_cameras
      seed: 0,1,2
