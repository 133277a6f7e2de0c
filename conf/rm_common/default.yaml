# Settings every reward model has; they belong to the VecEnv wrapper, not the model.
# Query the model only every k-th step of each env (1 = every step); the first and the
# terminal step of each episode are always scored.
every_k: 1
# Reward between queries: hold (repeat the last score) or extrapolate (linear, from the
# env's last two scores; the next score is not known yet when SB3 needs the reward).
fill: hold
