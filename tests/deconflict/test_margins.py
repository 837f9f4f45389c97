"""Per-pair margins: reduced only while one of a pair stands by a pad or spot the other is near."""

import numpy as np
import pytest

from gcs.deconflict.margins import ground_margins, stand_end, standing_s

from .helpers import track


def _fleet():
    # a and b: pads 6 m apart, landing spots far apart; c: landing spot 6.5 m from a's pad
    a = track([(0, 0, 0, 0), (2, 0, 0, 0), (5, 0, 0, 10), (15, 80, 0, 10), (18, 80, 0, 0)], "a")
    b = track([(0, 0, 6, 0), (3, 0, 6, 10), (13, 40, 60, 10), (16, 40, 60, 0)], "b")
    c = track([(0, 60, 60, 0), (3, 60, 60, 10), (13, 6.5, 0, 10), (16, 6.5, 0, 0)], "c")
    d = track([(0, 200, 0, 0), (3, 200, 0, 10), (13, 250, 0, 10), (16, 250, 0, 0)], "d")
    return [a, b, c, d]


def test_standing_times_are_the_waits_on_the_first_and_last_points():
    a = _fleet()[0]
    assert standing_s(a.t_s, a.enu_m) == (2.0, 18.0)
    assert standing_s(np.array([0.0, 5.0]), np.zeros((2, 3))) == (5.0, 0.0)  # never moves
    np.testing.assert_array_equal(stand_end(2.0, 18.0, [0, 2, 15, 18], [2, 5, 18, 30]),
                                  [0, -1, -1, 1])


def test_reduced_margins_name_both_vehicles_once_and_leave_the_others_full():
    gm, warnings = ground_margins(_fleet(), 5.0, 2.0, 2.0, 1.0)
    assert warnings == [
        "a and b: pads 6.00 m apart leave less than the horizontal margin: 0.98 m while either "
        "stands there, 2.00 m in the air",
        "a and c: pad and landing spot 6.50 m apart leave less than the horizontal margin: "
        "1.48 m while either stands there, 2.00 m in the air"]
    # a on its pad against b (its pad) and c (its landing spot); b on its pad against a
    assert gm.margin_m(0, 0, 1) == pytest.approx(0.98)
    assert gm.margin_m(0, 0, 2) == pytest.approx(1.48)
    assert gm.margin_m(1, 0, 0) == pytest.approx(0.98)
    assert gm.margin_m(2, 1, 0) == pytest.approx(1.48)
    # b on its landing spot is far from every ground point of a: full
    assert gm.margin_m(1, 1, 0) == 2.0
    # not standing, or a pair with nothing near on the ground: full
    assert gm.margin_m(0, -1, 1) == 2.0
    assert gm.margin_m(3, 0, 0) == 2.0 and gm.margin_m(0, 0, 3) == 2.0
    assert not gm.near(3) and gm.near(0) and gm.partners[0] == {1, 2}
    # the pair's radius: the smaller of the two sides, H + full when neither stands
    np.testing.assert_allclose(gm.radius_m([0, 0, 0], [0, -1, -1], [1, 1, 1], [-1, 0, -1]),
                               [5.98, 5.98, 7.0])
