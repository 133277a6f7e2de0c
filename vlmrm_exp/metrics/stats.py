"""Small statistics shared by evaluation, probes and the hacking monitor."""

from __future__ import annotations

import numpy as np


def pearson(a, b, min_n: int = 3) -> float | None:
    """Pearson correlation, or None when there are fewer than ``min_n`` pairs or either side is constant."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) < min_n or a.std() == 0 or b.std() == 0:
        return None
    return float(np.corrcoef(a, b)[0, 1])
