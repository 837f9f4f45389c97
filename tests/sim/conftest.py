"""Fixtures for the simulator tests (helpers live in simtools.py)."""

from __future__ import annotations

import logging

import pytest

from gcs.sim.ports import free_udp_base

log = logging.getLogger("tests.sim")


@pytest.fixture
def base_port_for():
    """Callable giving a base port with ``count`` consecutive free UDP ports."""
    return free_udp_base


@pytest.fixture(scope="session", autouse=True)
def quiet_mavsdk():
    """Route MAVSDK's own log lines into Python logging instead of stdout."""
    import mavsdk.logging as mlog

    def cb(level, message, file, line):
        log.debug("mavsdk[%s] %s", level, message)
        return True

    mlog.log_subscribe(cb)
    yield
