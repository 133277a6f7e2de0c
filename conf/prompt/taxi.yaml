# Prompts for taxi. The `clip` section is for embedding reward models (goal/baseline text and
# candidates for the prompt search); the `vlm` section for autoregressive VLMs.
name: taxi
clip:
  goal: a taxi at the hotel with the passenger dropped off
  baseline: a taxi in a small town with a passenger and a hotel
  # For the prompt search (conf/experiment/prompt_search.yaml indexes these: keep 4 goals, 3 baselines).
  candidates:
    goal:
      - a taxi at the hotel with the passenger dropped off
      - the passenger standing at the hotel
      - the taxi has delivered the passenger to the hotel
      - a yellow taxi parked next to the hotel
    baseline:
      - a taxi in a small town with a passenger and a hotel
      - a top-down map of a small town with a taxi
      - a yellow taxi on a road map
vlm: {}
