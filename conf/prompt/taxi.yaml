# Prompts for taxi. The `clip` section is for embedding reward models (goal/baseline text and
# candidates for the prompt search); the `vlm` section for autoregressive VLMs.
name: taxi
clip: {}
vlm: {}
