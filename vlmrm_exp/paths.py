"""Where the package finds its own files: never the source tree, so that an installed package
(``pip install .``, run from any directory) works as the repo does."""

from __future__ import annotations

from pathlib import Path

#: The Hydra configs, shipped inside the package (in the repo ``vlmrm_exp/conf`` links to ``conf/``).
CONF_DIR = Path(__file__).parent / "conf"
