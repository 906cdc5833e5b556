"""Fixtures for the ROS 2 tests: a random DDS domain per test, skipped when Cyclone DDS cannot run here."""

from __future__ import annotations

import random

import pytest


@pytest.fixture
def domain() -> int:
    """A DDS domain id in 100..200 (random per test, so parallel runs rarely meet), or skip."""
    try:
        from cyclonedds.domain import DomainParticipant
    except ImportError as err:
        pytest.skip(f"cyclonedds is not installed (the 'ros' extra): {err}")
    d = random.SystemRandom().randint(100, 200)
    try:
        DomainParticipant(d)
    except Exception as err:  # DDSException: no usable network interface, bad config...
        pytest.skip(f"cyclonedds cannot create a DomainParticipant on domain {d}: {err}")
    return d
