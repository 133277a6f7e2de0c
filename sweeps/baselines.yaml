# @package _global_
# Every env solved with its own reward first, as the study did (Section 4.1: "We first established
# baselines by successfully solving these environments using traditional algorithms before VLM
# integration"): rm=ground_truth on each env at its default CPU settings (algorithm, step count
# and n_envs from conf/env/<env>.yaml: our choices, see docs/departures.md), 3 seeds. FetchReach's
# own reward is sparse (-1/0), which SAC without HER did not solve in 20k steps (0.31 success,
# seed 0), so its baseline is the study's own, DDPG+HER at 0.0005 (experiment=study):
#   python -m vlmrm_exp -m experiment=baselines hydra.sweep.dir=outputs/multirun/baselines   # make baselines
#   python -m vlmrm_exp -m experiment=study env=fetch_reach rm=ground_truth seed=0,1,2 hydra.sweep.dir=outputs/multirun/baselines_fetch_reach
#   python -m vlmrm_exp task=success_table 'task.multirun_dir=[outputs/multirun/baselines,outputs/multirun/baselines_fetch_reach]'
# The table gives success over the evaluation episodes and steps to success: the first training
# step at which the rolling training success (last 100 episodes) reaches task.success_level
# (0.8, our choice).
# conf/experiment/baselines.yaml links here, so Hydra finds it as experiment=baselines.
defaults:
  - override /rm: ground_truth

task:
  video:
    n_episodes: 0

hydra:
  sweeper:
    params:
      env: glob(*,exclude=fetch_reach)  # every env config but FetchReach (its own line above)
      seed: 0,1,2
