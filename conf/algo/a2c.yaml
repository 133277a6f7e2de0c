# The study's CartPole algorithm (Section 4.1: "A2C for CartPole ... using learning rates of 0.0005").
name: a2c
_target_: stable_baselines3.A2C
# On-policy: rewards wait in the rollout until it ends (scoring.fill=interpolate corrects them there).
on_policy: true
action_spaces: [discrete, continuous]
policy: auto  # MultiInputPolicy for dict observations, MlpPolicy otherwise
kwargs: {learning_rate: 5.0e-4}
