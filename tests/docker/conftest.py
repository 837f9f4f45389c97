"""Fixtures of the Docker tests: a usable engine (or a skip saying why) and one compose project.

The stack tests (``@pytest.mark.docker``) bring up docker-compose.yml's containers, which takes
a minute or two and needs the images built from this working tree, so they run through
``./scripts/test-docker`` (it sets ``GCS_DOCKER_TESTS=1`` after building them); the plain suite
skips them with the reason.
"""

from __future__ import annotations

import os

import pytest

from tests.docker.compose import Compose, _run, engine_problem


@pytest.fixture(scope="session")
def docker_engine() -> None:
    """Skip unless a Docker engine answers, compose is there and the images are built."""
    problem = engine_problem()
    if problem:
        pytest.skip(problem)
    if os.environ.get("GCS_DOCKER_TESTS") != "1":
        pytest.skip("the stack tests run through ./scripts/test-docker, which builds the images "
                    "first (or set GCS_DOCKER_TESTS=1 once they are built)")
    image = os.environ.get("GCS_IMAGE", "gcs:latest")
    if _run(["docker", "image", "inspect", image], check=False).returncode != 0:
        pytest.skip(f"image {image} is not built: run ./scripts/test-docker")


@pytest.fixture(scope="module")
def project(docker_engine, request):
    """A compose project of its own, removed with its volumes afterwards (also on failure)."""
    base = os.environ.get("COMPOSE_PROJECT_NAME") or f"gcstest{os.getpid()}"
    name = f"{base}{request.module.__name__.rsplit('.', 1)[-1].removeprefix('test_')}"
    name = "".join(c for c in name.lower() if c.isalnum())
    env = {"GCS_IMAGE": os.environ.get("GCS_IMAGE", "gcs:latest")}
    c = Compose(name, env)
    c.down()
    yield c
    c.down()
