"""Fixtures of the motion tests: arms with other joint counts (tests/ik/dh_arms.py)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from arm5_pin import Arm

_spec = importlib.util.spec_from_file_location("dh_arms", Path(__file__).parents[1] / "ik" / "dh_arms.py")
dh_arms = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(dh_arms)


@pytest.fixture(scope="session", params=sorted(dh_arms.DH_ARMS), ids=lambda n: f"{n}dof")
def other_arm(request: pytest.FixtureRequest) -> Arm:
    """Each arm of ``dh_arms.DH_ARMS`` in turn (3, 4, 6 and 7 joints)."""
    return dh_arms.dh_arm(request.param)


@pytest.fixture(scope="session")
def arms() -> dict[int, Arm]:
    """The arms of ``dh_arms.DH_ARMS`` by joint count."""
    return {n: dh_arms.dh_arm(n) for n in dh_arms.DH_ARMS}
