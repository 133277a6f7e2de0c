# Reward landscape without training (vlmrm_exp/analysis/landscape.py; the study's Figure 2): set the env
# to each value of one state variable, render, score with the run's reward model (any rm), plot reward
# against the variable with the target marked, and compute the peak ratio (landscape.json + .png).
#   python -m vlmrm_exp task=landscape env=cartpole rm=clip
#   python -m vlmrm_exp task=landscape env=cartpole rm=clip task.variable=cart_position
# The prompt and alpha searches run it over candidates: experiment=prompt_search / alpha_search.
name: landscape
_target_: vlmrm_exp.analysis.landscape.landscape
# The swept variable; null = the env's first below.
variable: null
# Evenly spaced values from low to high (the target is always added as a point).
points: 41
# Per env: the variables one can sweep, their range and the target state (marked in the plot and the
# peak ratio's numerator). CartPole fails at |pole angle| > 0.21 rad and |cart position| > 2.4.
sweeps:
  cartpole:
    pole_angle: {low: -0.4, high: 0.4, target: 0.0}
    cart_position: {low: -2.4, high: 2.4, target: 0.0}
  pendulum:
    angle: {low: -3.14159, high: 3.14159, target: 0.0}
# The other state variables, held fixed (unset ones are 0: pole upright, cart centred, at rest);
# e.g. +task.base_state.pole_angle=0.1 while sweeping the cart position.
base_state: {}
# Nothing to show progress for; the key exists so overrides shared by all tasks apply here too.
progress_bar: false
