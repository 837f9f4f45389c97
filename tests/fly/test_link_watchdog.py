"""The heartbeat watchdog's allowance for this machine's own scheduling (gcs.link)."""

from gcs.link.mavsdk import LagAllowance


def test_allowance_is_twice_the_worst_lateness_within_the_window():
    a = LagAllowance(window_s=10.0)
    assert a.allowance_s(0.0) == 0.0
    a.observe(0.30, 0.0)
    a.observe(0.01, 1.0)
    assert a.allowance_s(5.0) == 0.6
    a.observe(0.05, 9.0)
    # the 0.3 s stall left the window; the worst since is 0.05 s
    assert a.allowance_s(10.5) == 0.1
    # a quiet machine again: no allowance, the vehicle's own deadline alone
    assert a.allowance_s(19.5) == 0.0


def test_a_sleep_that_came_early_adds_nothing():
    a = LagAllowance()
    a.observe(-0.002, 0.0)
    assert a.allowance_s(0.1) == 0.0
