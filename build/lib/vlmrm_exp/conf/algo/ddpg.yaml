name: ddpg
_target_: stable_baselines3.DDPG
action_spaces: [continuous]
policy: auto
# Gaussian exploration noise, as a fraction of the action range.
action_noise_std: 0.1
kwargs: {learning_rate: 5.0e-4}
