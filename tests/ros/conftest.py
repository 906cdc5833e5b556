"""Fixtures for the ROS 2 tests: a DDS domain of its own per test, skipped when Cyclone DDS cannot run."""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

#: The domains the tests use; each is held by one test at a time across every process on the machine.
DOMAINS = range(100, 201)

#: The domains this process has claimed, least recently first (a dict keeps insertion order).
_USED: dict[int, None] = {}


def _claim() -> tuple[int, int]:
    """A domain no other test process holds, and the open lock file that holds it (``fcntl.flock``).

    Two test runs at once (two checkouts, a helper's worktree) would otherwise meet on one domain now and
    then and see each other's messages; a lock file per domain in the temporary folder rules that out.
    """
    folder = Path(tempfile.gettempdir())
    # Domains this process has not used yet first, then the least recently used: a participant an earlier
    # test left to the garbage collector (or a child process still exiting) must not meet this one.
    fresh = [d for d in DOMAINS if d not in _USED]
    order = random.SystemRandom().sample(fresh, len(fresh)) + list(_USED)
    for d in order:
        fd = os.open(folder / f"deixis-test-dds-domain-{d}.lock", os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        _USED.pop(d, None)
        _USED[d] = None
        return d, fd
    pytest.skip(f"every test DDS domain {DOMAINS.start}..{DOMAINS.stop - 1} is held by another test process")


@pytest.fixture
def domain() -> Iterator[int]:
    """A DDS domain id in 100..200 held by this test alone (see :func:`_claim`), or skip."""
    try:
        from cyclonedds.domain import DomainParticipant
    except ImportError as err:
        pytest.skip(f"cyclonedds is not installed (the 'ros' extra): {err}")
    d, fd = _claim()
    try:
        try:
            DomainParticipant(d)
        except Exception as err:  # DDSException: no usable network interface, bad config...
            pytest.skip(f"cyclonedds cannot create a DomainParticipant on domain {d}: {err}")
        yield d
    finally:
        os.close(fd)
