"""gcs's Savitzky-Golay gives scipy.signal.savgol_filter(mode="interp")'s numbers, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import savgol_coeffs as scipy_coeffs
from scipy.signal import savgol_filter

from gcs.revise.smoothing import savgol, savgol_coeffs

# (samples, window, polyorder): symmetric weights (pairwise sums) and ones that are not
# symmetric to the last bit (5/4, 11/3: scipy.ndimage then sums them one by one); windows as
# long as the track
CASES = [(100, 31, 3), (31, 31, 3), (200, 5, 2), (1000, 61, 3), (9, 7, 4), (60, 5, 4),
         (80, 11, 3), (40, 13, 5), (7, 3, 0), (301, 301, 3)]


@pytest.mark.parametrize(("n", "window", "polyorder"), CASES)
def test_savgol_is_scipys_to_the_bit(n, window, polyorder):
    rng = np.random.default_rng(n + window + polyorder)
    rows = rng.normal(size=(3, n)) * 50 + rng.normal(size=(3, 1)) * 1000
    assert np.array_equal(savgol_coeffs(window, polyorder), scipy_coeffs(window, polyorder))
    want = savgol_filter(rows, window, polyorder, axis=-1, mode="interp")
    got = savgol(rows, window, polyorder)
    assert np.array_equal(got, want)
    assert got.shape == rows.shape


def test_savgol_keeps_a_cubic_and_leaves_its_input_alone():
    x = np.linspace(-3, 3, 41)
    rows = np.stack([x**3 - 2 * x, 0.5 * x**2, np.full_like(x, 7.0)])
    before = rows.copy()
    np.testing.assert_allclose(savgol(rows, 15, 3), rows, atol=1e-9)
    assert np.array_equal(rows, before)
