"""Small numpy helpers for ragged data laid end to end (groups of rows, one after another).

No I/O; integers in, integers out.
"""

from __future__ import annotations

import numpy as np


def ranks(counts: np.ndarray) -> np.ndarray:
    """For groups of ``counts`` rows laid end to end: each row's 0-based rank in its group.

    >>> ranks(np.array([2, 0, 3])).tolist()
    [0, 1, 0, 1, 2]
    """
    counts = np.asarray(counts)
    return np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
