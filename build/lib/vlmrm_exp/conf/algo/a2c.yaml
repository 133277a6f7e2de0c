# The study's CartPole baseline (learning rate 5e-4).
name: a2c
_target_: stable_baselines3.A2C
action_spaces: [discrete, continuous]
policy: auto  # MultiInputPolicy for dict observations, MlpPolicy otherwise
kwargs: {learning_rate: 5.0e-4}
