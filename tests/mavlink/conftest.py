"""Fixtures for tests/mavlink (the harness itself is in mav_harness.py)."""
import pytest

from mav_harness import Harness


@pytest.fixture
def harness():
    h = Harness()
    yield h
    h.close()


@pytest.fixture
def running(harness):
    """A harness polled in the background at 2x real time."""
    harness.run_background(speed=2.0)
    return harness
