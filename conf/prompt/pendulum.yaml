# Prompts for pendulum. The `clip` section is for embedding reward models (goal/baseline text and
# candidates for the prompt search); the `vlm` section for autoregressive VLMs.
name: pendulum
clip:
  goal: a pendulum pointing straight up
  baseline: a pendulum
  # For the prompt search (conf/experiment/prompt_search.yaml indexes these: keep 4 goals, 3 baselines).
  candidates:
    goal:
      - a pendulum pointing straight up
      - a red rod standing vertically upright
      - an inverted pendulum balanced upright above its pivot
      - a vertical red bar above a black dot
    baseline:
      - a pendulum
      - a red rod on a white background
      - a red rod attached to a pivot
vlm: {}
