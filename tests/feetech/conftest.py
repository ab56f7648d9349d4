"""Fixtures of the Feetech bus tests: the loopback bus of ``loopback.py`` (registered as
``feetech_loopback`` by the suite's conftest)."""

from __future__ import annotations

from collections.abc import Iterator

import feetech_loopback as loopback
import pytest


@pytest.fixture
def loop_bus() -> Iterator[object]:
    """Six loopback servos with IDs 1..6 on a pseudo-terminal."""
    with loopback.LoopbackBus(loopback.so101_servos(6)) as bus:
        yield bus


@pytest.fixture
def so101_params():
    """The calibrated SO-101 description (IDs 1..6)."""
    from arm5_pin.description import ArmParams

    return ArmParams.from_toml(loopback.so101_toml())
