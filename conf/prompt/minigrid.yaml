# Prompts for minigrid. The `clip` section is for embedding reward models (goal/baseline text and
# candidates for the prompt search); the `vlm` section for autoregressive VLMs.
name: minigrid
clip:
  # The study's MiniGrid pair (Figure 6).
  goal: grid with red triangle on top of green square
  baseline: grid with red triangle and green square
  # For the prompt search (conf/experiment/prompt_search.yaml indexes these: keep 4 goals, 3 baselines).
  candidates:
    goal:
      - grid with red triangle on top of green square
      - a red triangle on a green square
      - the red triangle has reached the green square
      - a red triangle inside the green square in the corner of a grid
    baseline:
      - grid with red triangle and green square
      - a grid with a red triangle and a green square far apart
      - a black grid surrounded by grey walls
vlm: {}
