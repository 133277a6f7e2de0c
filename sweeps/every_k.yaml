# @package _global_
# The study's every-k proposal, measured: "only evaluate the reward with the VLM every kth timestep
# and interpolate the reward in between (Although we did not get a chance to experiment with this in
# practice)" (Section 5.2). FetchReach with depth_blind and SAC from the defaults, the one-camera
# setting where the hack appears (camera=study45); k in {2, 4, 8} x fill in {hold, extrapolate,
# interpolate} x seeds (27 runs; our choice of grid), beside k=1 (fill does not matter there):
#   python -m vlmrm_exp -m experiment=every_k hydra.sweep.dir=outputs/multirun/every_k
#   python -m vlmrm_exp -m experiment=every_k scoring.every_k=1 scoring.fill=hold hydra.sweep.dir=outputs/multirun/every_k1
#   python -m vlmrm_exp task=report 'task.multirun_dir=[outputs/multirun/every_k1,outputs/multirun/every_k]' 'task.metrics=[success_rate,within_0_12,corridor_share_0_05,rm_calls_per_step,train_time_s]'
# conf/experiment/every_k.yaml links here, so Hydra finds it as experiment=every_k.
defaults:
  - override /env: fetch_reach
  - override /camera: study45

hydra:
  sweeper:
    params:
      seed: 0,1,2
      scoring.every_k: 2,4,8
      scoring.fill: hold,extrapolate,interpolate
