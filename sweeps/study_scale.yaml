# @package _global_
# The study's scale, for GPU machines (its Section 4.1): "128 environments for parallel data
# collection", "learning rates of 0.0005", and its algorithm per env: "A2C for CartPole, PPO for
# the discrete environments (Minigrid and Taxi), and DDPG+HER for FetchReach". HER relabels through
# the env's own reward, so a VLM-reward run uses DDPG without it: our reading (ddpg_her stays the
# ground-truth baseline). The env configs already pick A2C and PPO; FetchReach's
# default is SAC, so name the algorithm there (validate() says so otherwise):
#   python -m vlmrm_exp experiment=study_scale env=cartpole rm=qwen25vl
#   python -m vlmrm_exp experiment=study_scale env=taxi rm=gemma3
#   python -m vlmrm_exp experiment=study_scale env=fetch_reach algo=ddpg rm=gemma3 camera=study45
#   python -m vlmrm_exp experiment=study_scale env=fetch_reach algo=ddpg_her rm=ground_truth
#   python -m vlmrm_exp experiment=study_scale env=fetch_reach algo=ddpg rm=gemma3 --cfg job   # check it
# Step counts: the study reports wall time (Section 5.2: "Fetch Reach training taking approximately
# 35 hours"; Section 4.1: "4 NVIDIA RTX A6000 GPUs"), not
# steps; the numbers below are our estimates of runs of that kind. Override total_timesteps.
# conf/experiment/study_scale.yaml links here, so Hydra finds it as experiment=study_scale.
study:
  preset: study_scale
  # env -> the algorithms the study used there (validate() refuses others under this preset)
  algos:
    cartpole: [a2c]
    minigrid: [ppo]
    taxi: [ppo]
    fetch_reach: [ddpg, ddpg_her]
  total_timesteps:
    cartpole: 500000
    minigrid: 500000
    taxi: 1000000
    fetch_reach: 1000000

n_envs: 128
total_timesteps: ${oc.select:study.total_timesteps.${env.name},${env.total_timesteps}}
algo:
  kwargs:
    learning_rate: 5.0e-4
env:
  algo_kwargs:
    # PPO's default 2048 steps per env per update would be 262k steps with 128 envs: 16 per env
    # keeps SB3's default rollout of 2,048 steps per update.
    ppo: {n_steps: 16}
