"""Fixtures for the simulator tests (helpers live in simtools.py)."""

from __future__ import annotations

import logging

import pytest

from .simtools import free_base_port

log = logging.getLogger("tests.sim")


@pytest.fixture
def base_port_for():
    """Callable giving a base port with ``count`` consecutive free UDP ports."""
    return free_base_port


@pytest.fixture(scope="session", autouse=True)
def quiet_mavsdk():
    """Route MAVSDK's own log lines into Python logging instead of stdout."""
    import mavsdk.logging as mlog

    def cb(level, message, file, line):
        log.debug("mavsdk[%s] %s", level, message)
        return True

    mlog.log_subscribe(cb)
    yield
