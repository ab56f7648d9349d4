"""Shared fixtures and the hypothesis profile of the test suite."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from arm5_pin import Arm

# Deterministic runs: the same examples on every machine and every run.
settings.register_profile(
    "arm5", derandomize=True, deadline=None, print_blob=True, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("arm5")


@pytest.fixture(scope="session")
def arm() -> Arm:
    """The paper's arm (shared; tests must not modify it)."""
    return Arm.default()


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded random generator, fresh for every test."""
    return np.random.default_rng(12345)
