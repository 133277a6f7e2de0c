"""vlmrm_exp: vision-language models as reward models, and how agents hack them."""

from vlmrm_exp import schemas  # noqa: F401  (the config groups' typed schemas, before any compose)
