"""Fixtures of the generator tests: builds of the example projects (made once per session), colcon
builds of them, and an isolated ROS 2 environment for the processes the ROS tests start."""

from __future__ import annotations

import os
import random
from pathlib import Path

import pytest

from generator_helpers import FOOTBALL, HERE, THESIS, clean_shm, shm_files, colcon_build, rclpy_problem


def pytest_collection_modifyitems(config, items):
    problem = None
    for item in items:
        if "ros" in item.keywords and item.path.is_relative_to(HERE):
            if problem is None:
                problem = rclpy_problem() or ""
            if problem:
                item.add_marker(pytest.mark.skip(reason=f"ROS 2 test skipped: {problem}"))


@pytest.fixture(scope="session")
def football_out(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("football")
    from generator import build

    result = build([str(FOOTBALL)], out)
    assert result.ok, [f"{d.file}:{d.range.start.line + 1}: {d.message}" for d in result.diagnostics]
    return out


@pytest.fixture(scope="session")
def thesis_out(tmp_path_factory) -> Path:
    if not THESIS.is_dir():
        pytest.skip(f"the thesis's robot files are not at {THESIS}")
    out = tmp_path_factory.mktemp("thesis")
    from generator import build

    result = build([str(THESIS)], out)
    assert result.ok, [f"{d.file}:{d.range.start.line + 1}: {d.message}" for d in result.diagnostics]
    return out


@pytest.fixture(scope="session")
def football_install(football_out) -> Path:
    return colcon_build(football_out / "ros2_ws")


@pytest.fixture(scope="session")
def ros_env():
    """Environment for the ROS processes of a test: localhost only, a random domain, and a check
    that they leave no Fast DDS shared-memory files behind."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    # A domain of our own, even when the session has one: two test sessions on one machine must not
    # drive each other's simulated robots.
    env["ROS_DOMAIN_ID"] = str(random.randint(1, 101))
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["PYTHONUNBUFFERED"] = "1"
    before = shm_files()
    yield env
    clean_shm(before)


