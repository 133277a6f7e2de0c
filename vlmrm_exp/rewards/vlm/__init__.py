"""Autoregressive VLM reward models: a frame (or two) and a prompt in, a number out.

- backend.py: the interface to whatever runs the VLM (VLMRequest -> VLMAnswer), and BACKENDS.
- prompting.py: the conversations (few-shot examples first, then the query).
- modes.py: rm.mode as two classes (Absolute, Relative) behind one interface, Mode.
- parsing.py: numbers out of answers, clipped to the prompt's scale, fallbacks counted.
- model.py: VLMReward, the RewardModel the pipeline calls.
- transformers_backend.py / vllm_backend.py: the two backends.
- tiny.py: tiny random-weight models built offline, for tests and plumbing.

Nothing heavy is imported here: torch/transformers/openai load only inside the chosen backend.
"""
