"""The shared defaults validate themselves, and the airborne test is the one threshold."""

from __future__ import annotations

import math

import pytest

from gcs.core.limits import AIRBORNE_FRACTION, Kinematics, Separation, is_airborne


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_separation_rejects_non_positive(bad):
    with pytest.raises(ValueError, match="h_m"):
        Separation(h_m=bad)


def test_kinematics_rejects_non_positive():
    with pytest.raises(ValueError, match="descent_m_s"):
        Kinematics(descent_m_s=0.0)


def test_airborne_threshold():
    assert is_airborne(True, AIRBORNE_FRACTION * 10.0, 10.0)
    assert not is_airborne(True, AIRBORNE_FRACTION * 10.0 - 0.01, 10.0)
    assert not is_airborne(False, 20.0, 10.0)
