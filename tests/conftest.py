"""Shared fixtures for the cross-package tests."""
from __future__ import annotations

import os

import pytest

os.environ.setdefault("ROS_LOG_DIR", os.path.join(os.path.dirname(__file__), "..", "build", "ros_log"))


@pytest.fixture
def domain_id():
    """A private ROS domain for this test (parallel runs never cross-talk)."""
    from mgs_twin.lockstep.domain import private_domain
    with private_domain() as d:
        yield d
