# The study's MiniGrid and Taxi algorithm (Section 4.1: "PPO for the discrete environments (Minigrid
# and Taxi) ... using learning rates of 0.0005").
name: ppo
_target_: stable_baselines3.PPO
# On-policy: rewards wait in the rollout until it ends (scoring.fill=interpolate corrects them there).
on_policy: true
action_spaces: [discrete, continuous]
policy: auto
kwargs: {learning_rate: 5.0e-4}
