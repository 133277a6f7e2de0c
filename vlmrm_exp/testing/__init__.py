"""Test-only models: never for results.

- scripted_vlm.py: a VLM backend that answers a number computed from the query's pixels
  (``rm=vlm_scripted``), so the real VLMReward prompt/parse/mode path runs on answers that carry
  the state's signal, deterministically and at no cost.
"""
