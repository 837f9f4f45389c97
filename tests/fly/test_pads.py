"""Where vehicles stand before arming (gcs.fly.pads): pure geometry, no vehicles."""

import numpy as np

from gcs.fly.pads import ground_clash

NAMES = ["a", "b", "c"]
PADS = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
ALL = np.ones(3, bool)


def test_vehicles_on_their_own_pads_apart_are_fine():
    assert ground_clash(NAMES, PADS + 0.4, PADS, ALL, 5.0) is None


def test_closest_pair_closer_than_h_is_named_with_the_distance():
    stand = np.array([[0.0, 0.0], [3.0, 0.0], [21.0, 0.0]])
    (pair, line) = ground_clash(NAMES, stand, PADS, ALL, 5.0)
    assert pair == ("a", "b")
    assert line.startswith("a and b stand 3.0 m apart on the ground")


def test_a_vehicle_in_the_air_stands_nowhere():
    stand = np.array([[0.0, 0.0], [1.0, 0.0], [20.0, 0.0]])
    assert ground_clash(NAMES, stand, PADS, np.array([True, False, True]), 5.0) is None


def test_on_another_pad_only_when_nearer_to_it_than_to_its_own():
    # c stands 6 m from its pad and 4 m from b's (b is elsewhere): on b's pad
    stand = np.array([[0.0, 0.0], [14.0, 20.0], [14.0, 0.0]])
    (pair, line) = ground_clash(NAMES, stand, PADS, ALL, 5.0)
    assert pair == ("c", "b") and "4.0 m from b's pad" in line and "6.0 m from its own" in line
    # pads 4 m apart (planned so), each on its own: the pair rule, not the pad rule, speaks
    pads = np.array([[0.0, 0.0], [4.0, 0.0], [20.0, 0.0]])
    (pair, line) = ground_clash(NAMES, pads, pads, ALL, 3.0) or (None, None)
    assert pair is None
    # and without the pad rule (the vehicles are taken to their pads first), only pairs count
    assert ground_clash(NAMES, stand, PADS, ALL, 5.0, own_pads=False) is None


def test_every_gcs_error_has_its_problem_apart_from_what_it_is_about():
    from gcs.errors import GcsError, GroundClash, InputError, VehicleTimeout

    plain = GcsError("no plan")
    assert (plain.problem, plain.vehicle, plain.path, str(plain)) == ("no plan", None, None,
                                                                       "no plan")
    v = VehicleTimeout("v2", "not armable within 5 s")
    assert (v.problem, v.vehicle, str(v)) == ("not armable within 5 s", "v2",
                                              "vehicle v2: not armable within 5 s")
    f = InputError("time goes backwards", path="a.csv", where="line 3")
    assert (f.problem, f.path, str(f)) == ("time goes backwards", "a.csv",
                                           "a.csv: line 3: time goes backwards")
    g = GroundClash(("a", "b"), "a and b stand 0.3 m apart")
    assert (g.vehicles, str(g), g.problem) == (("a", "b"), "a and b stand 0.3 m apart",
                                               "a and b stand 0.3 m apart")
