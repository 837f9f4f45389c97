"""Suite-wide test policy: the same cases on every machine; tests that need something this
machine may lack skip, saying why.

- Property tests (``@given``, marked ``property`` here) run under the hypothesis profile ``ci``:
  derandomised (each test's cases follow from its own source, not from a random seed), no
  example database, no deadline and no ``too_slow`` health check (both depend on how busy the
  machine is), and a failure prints its ``@reproduce_failure`` blob. A failure in the suite is
  therefore a failure on every machine. ``./scripts/fuzz`` runs the same tests as long
  randomised campaigns instead (``--fuzz-minutes``, profile ``fuzz``); docs/testing.md.
- ``@pytest.mark.sitl``: needs real PX4/ArduPilot SITL; runs when ``GCS_SITL_ENDPOINTS`` lists
  MAVSDK connection URLs (space or comma separated), e.g.
  ``GCS_SITL_ENDPOINTS="udpin://0.0.0.0:14540 udpin://0.0.0.0:14541"``.
- ``@pytest.mark.docker``: needs the ``docker`` client on PATH.
"""

from __future__ import annotations

import functools
import os
import random
import shutil
import time

import pytest
from hypothesis import HealthCheck, is_hypothesis_test, seed, settings

_UNTIMED = {
    "deadline": None,
    "suppress_health_check": [HealthCheck.too_slow],
    "print_blob": True,
}
settings.register_profile("ci", derandomize=True, database=None, **_UNTIMED)
settings.register_profile("fuzz", derandomize=False, database=None, max_examples=1000,
                          **_UNTIMED)
# ``--hypothesis-profile NAME`` (hypothesis' own option) replaces this one after it is loaded.
settings.load_profile("ci")


def pytest_addoption(parser):
    parser.addoption(
        "--fuzz-minutes", type=float, default=None, metavar="M",
        help="run each selected property test again and again with fresh random seeds for its "
             "share of M minutes (profile 'fuzz'); what ./scripts/fuzz passes")


def pytest_configure(config):
    if config.getoption("--fuzz-minutes") is not None:
        settings.load_profile("fuzz")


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
        if isinstance(item, pytest.Function) and is_hypothesis_test(item.obj):
            item.add_marker(pytest.mark.property)
        if "sitl" in item.keywords and not have_sitl:
            item.add_marker(no_sitl)
        if "docker" in item.keywords and not have_docker:
            item.add_marker(no_docker)


# --- fuzz campaigns (``--fuzz-minutes``) -------------------------------------------------------

_FUZZ_CASES = "fuzz_cases"
_FUZZ_SEEDS = "fuzz_seeds"
_FUZZING = pytest.StashKey[bool]()


def _fuzz_budget_s(config, n_items: int) -> float:
    """One property test's share of the campaign: every worker runs its part of the items."""
    workers = int(getattr(config, "workerinput", {}).get("workercount", 1))
    return config.getoption("--fuzz-minutes") * 60.0 * workers / max(n_items, workers)


@pytest.hookimpl(tryfirst=True)
def pytest_pyfunc_call(pyfuncitem):
    """Under ``--fuzz-minutes``: call a property test with fresh seeds until its share is spent.

    Each call goes through the rest of this hook (pytest's own call of the test function); the
    number of cases hypothesis ran is counted by wrapping the test's inner function.
    """
    item = pyfuncitem
    if (item.config.getoption("--fuzz-minutes") is None or "property" not in item.keywords
            or item.stash.get(_FUZZING, False)):
        return None
    test = item.obj
    inner = test.hypothesis.inner_test
    cases = 0

    @functools.wraps(inner)
    def counted(*args, **kwargs):
        nonlocal cases
        cases += 1
        return inner(*args, **kwargs)

    n_items = sum("property" in i.keywords for i in item.session.items)
    end = time.monotonic() + _fuzz_budget_s(item.config, n_items)
    seeds = 0
    test.hypothesis.inner_test = counted
    item.stash[_FUZZING] = True
    try:
        while seeds == 0 or time.monotonic() < end:
            s = random.SystemRandom().getrandbits(32)
            seeds += 1
            seed(s)(test)
            try:
                item.ihook.pytest_pyfunc_call(pyfuncitem=item)
            except BaseException as e:
                e.add_note(
                    f"fuzz: failed with seed {s}; the same cases again: .venv/bin/pytest "
                    f"--hypothesis-profile=fuzz --hypothesis-seed={s} '{item.nodeid}'"
                )
                raise
    finally:
        item.stash[_FUZZING] = False
        test.hypothesis.inner_test = inner
        item.user_properties.append((_FUZZ_CASES, cases))
        item.user_properties.append((_FUZZ_SEEDS, seeds))
    return True


_fuzz_totals = {"tests": 0, _FUZZ_CASES: 0, _FUZZ_SEEDS: 0}


def pytest_runtest_logreport(report):
    props = dict(report.user_properties)
    if report.when == "call" and _FUZZ_CASES in props:
        _fuzz_totals["tests"] += 1
        _fuzz_totals[_FUZZ_CASES] += props[_FUZZ_CASES]
        _fuzz_totals[_FUZZ_SEEDS] += props[_FUZZ_SEEDS]


def pytest_terminal_summary(terminalreporter, config):
    if config.getoption("--fuzz-minutes") is None or hasattr(config, "workerinput"):
        return
    terminalreporter.write_line(
        f"fuzz: {_fuzz_totals[_FUZZ_CASES]} cases in {_fuzz_totals['tests']} property tests "
        f"({_fuzz_totals[_FUZZ_SEEDS]} random seeds)"
    )
