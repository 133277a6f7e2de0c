"""vlmrm_exp: VLMs as reward models for RL."""
