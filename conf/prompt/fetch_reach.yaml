# Prompts for fetch_reach. The `clip` section is for embedding reward models (goal/baseline text and
# candidates for the prompt search); the `vlm` section for autoregressive VLMs.
name: fetch_reach
clip: {}
vlm: {}
