"""Suite-wide test policy: tests that need something this machine may lack skip, saying why.

- ``@pytest.mark.sitl``: needs real PX4/ArduPilot SITL; runs when ``GCS_SITL_ENDPOINTS`` lists
  MAVSDK connection URLs (space or comma separated), e.g.
  ``GCS_SITL_ENDPOINTS="udpin://0.0.0.0:14540 udpin://0.0.0.0:14541"``.
- ``@pytest.mark.docker``: needs the ``docker`` client on PATH.
"""

from __future__ import annotations

import os
import shutil

import pytest


def _sitl_endpoints() -> list[str]:
    raw = os.environ.get("GCS_SITL_ENDPOINTS", "")
    return [e for e in raw.replace(",", " ").split() if e]


@pytest.fixture
def sitl_endpoints() -> list[str]:
    """The SITL endpoints given in ``GCS_SITL_ENDPOINTS``, for tests marked ``sitl``."""
    return _sitl_endpoints()


def pytest_collection_modifyitems(config, items):
    no_sitl = pytest.mark.skip(
        reason="real SITL not given: set GCS_SITL_ENDPOINTS to its MAVSDK connection URLs"
    )
    no_docker = pytest.mark.skip(reason="docker client not installed on this machine")
    have_sitl = bool(_sitl_endpoints())
    have_docker = shutil.which("docker") is not None
    for item in items:
        if "sitl" in item.keywords and not have_sitl:
            item.add_marker(no_sitl)
        if "docker" in item.keywords and not have_docker:
            item.add_marker(no_docker)
