# Prompts for fetch_reach. The `clip` section is for embedding reward models (goal/baseline text and
# candidates for the prompt search); the `vlm` section for autoregressive VLMs.
name: fetch_reach
clip:
  goal: a robot gripper touching the red ball
  baseline: a robot arm and a red ball
  # For the prompt search (conf/experiment/prompt_search.yaml indexes these: keep 4 goals, 3 baselines).
  candidates:
    goal:
      - a robot gripper touching the red ball
      - the robot's fingers at the red sphere
      - a robotic arm reaching the red target
      - the gripper covering the red dot
    baseline:
      - a robot arm and a red ball
      - a robot arm on a table
      - a fetch robot and a red sphere
vlm: {}
