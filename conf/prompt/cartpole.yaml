# Prompts for cartpole. The `clip` section is for embedding reward models (goal/baseline text and
# candidates for the prompt search); the `vlm` section for autoregressive VLMs.
name: cartpole
clip:
  # The study's best CartPole pair (Figure 2).
  goal: vertical pole
  baseline: a cart with a pole on it
  # For the prompt search (conf/experiment/prompt_search.yaml indexes these: keep 4 goals, 3 baselines).
  candidates:
    goal:
      - vertical pole
      - a pole standing upright on a cart
      - a wooden pole standing perfectly vertical on a cart
      - a cart in the middle of the screen with an upright pole on top
    baseline:
      - a cart with a pole on it
      - a cart on a track
      - a black cart with a brown pole
vlm: {}
