"""gcs.core.arrays: ranks within groups laid end to end."""

import numpy as np

from gcs.core.arrays import ranks


def test_ranks_count_up_within_each_group_including_empty_ones():
    rng = np.random.default_rng(0)
    counts = rng.integers(0, 5, size=50)
    expected = [r for c in counts for r in range(c)]
    assert ranks(counts).tolist() == expected
    assert ranks(np.array([2, 0, 3])).tolist() == [0, 1, 0, 1, 2]
    assert ranks(np.zeros(0, dtype=int)).size == 0
