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
vlm:
  # The study's appendix A.2 prompt (absolute mode), the answer format made explicit.
  system: >-
    You are a reward model for reinforcement learning. You are shown rendered frames of an
    environment and answer with a single number only.
  objective: Swing the pendulum up and balance it upright on top of the blue circle (its pivot).
  absolute:
    instruction: |-
      Based on the image, assess how well the pendulum is balanced on top of the blue circle in the center of the image. Note that the pivot point of the pendulum is the blue circle in the center of the image. If the blue circle is at the top of the pendulum, this means the pendulum is upside down.
      - A reward of 1.0 should be given if the pendulum is perfectly balanced on top of the blue circle.
      - A reward of 0.0 should be given if the pendulum is hanging straight down.
      - For states in between, interpolate the reward. For example:
        - Slightly off the blue circle should get a high reward (e.g., 0.9-0.95).
        - Being horizontal should get a low-to-moderate reward (e.g., 0.2-0.3).
      {calibration}
      Answer with the reward only: a number from {low} to {high} with at most two decimals.
    calibration: Example frames with their rewards are given for calibration.
    query: "Reward for this frame:"
    scale: [0.0, 1.0]
    integer: false
    regex: '(0(\.[0-9]{1,2})?|1(\.0{1,2})?)'
  relative:
    instruction: |-
      Objective: {objective}
      You are shown an earlier frame and the current frame of the same episode. Answer 1 if the current frame is closer to the objective than the earlier one (progress), 0 if there is no meaningful change, and -1 if it is further from the objective (regression).
      {calibration}
      Answer with 1, 0 or -1 only.
    calibration: Example frame pairs with their answers are given for calibration.
    query: "Progress from the earlier to the current frame (1, 0 or -1):"
    regex: '(-1|0|1)'
