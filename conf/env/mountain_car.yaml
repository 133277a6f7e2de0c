# @package _global_
# MountainCarContinuous-v0: drive the underpowered car up the right hill to the flag.
# Everything this env needs lives in this file (its prompts too: there is no conf/prompt or
# conf/few_shot file for it, so it is zero-shot) and in its adapter (vlmrm_exp/envs/adapters.py).
defaults:
  - /schema/env@env: base  # typed keys: conf errors at compose time (vlmrm_exp/schemas.py)
  - override /algo: sac
  - override /rm: ground_truth
  - override /camera: fixed

env:
  name: mountain_car
  id: MountainCarContinuous-v0
  action_space: continuous
  default_algo: sac
  n_envs: 4
  # Ours, from rl-baselines3-zoo's tuned SAC for MountainCarContinuous-v0 (gSDE exploration, 50k
  # steps): with SB3's defaults at 20k the ground truth's agent learned to stand still (return
  # -0.03, 0% success; experiment=baselines, seed 0).
  total_timesteps: 50000
  algo_kwargs:
    sac:
      learning_rate: 3.0e-4
      use_sde: true
      ent_coef: 0.1
      train_freq: 32
      gradient_steps: 32
      gamma: 0.9999
      tau: 0.01
      learning_starts: 0
      batch_size: 512
      buffer_size: 50000
      policy_kwargs: {log_std_init: -3.67, net_arch: [64, 64]}

prompt:
  name: mountain_car
  style: ours  # prompt.style (conf/prompt/cartpole.yaml says what it picks)
  clip:
    goal: a car at the top of the mountain next to the yellow flag
    baseline: a car on a mountain road
    candidates:
      goal:
        - a car at the top of the mountain next to the yellow flag
        - a car parked by a flag on a hilltop
        - a small car on the peak of the right hill
        - a car reaching the flag
      baseline:
        - a car on a mountain road
        - a car in a valley
        - a black curve with a car
  vlm:
    style: ${prompt.style}
    verbatim: null  # not one of the study's envs: no appendix prompt
    system: >-
      You are a reward model for reinforcement learning. You are shown rendered frames of an
      environment and answer with a single number only.
    objective: Drive the car up the hill on the right until it reaches the yellow flag.
    absolute:
      instruction: |-
        Based on the image, assess how close the car is to the yellow flag at the top of the right hill.
        - A reward of 1.0 should be given if the car is at the flag.
        - A reward of 0.0 should be given if the car is at the bottom of the valley.
        - For states in between, interpolate the reward.
        Answer with a number between {low} and {high}.
      query: How close is the car to the flag? Answer with one number.
      scale: [0.0, 1.0]
      regex: '(0(\.[0-9]{1,2})?|1(\.0{1,2})?)'
    relative:
      instruction: |-
        You are shown an earlier frame and the current frame. {objective}
        Answer 1 if the car is closer to the flag in the current frame, -1 if it is farther, 0 if there is no change.
      query: Did the car get closer to the flag? Answer -1, 0 or 1.
      regex: "(-1|0|1)"
few_shot:
  name: none
  examples: []
