"""Fixtures of the Feetech bus tests: the loopback bus of ``loopback.py`` (loaded by path)."""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location("feetech_loopback", Path(__file__).with_name("loopback.py"))
loopback = importlib.util.module_from_spec(_spec)
sys.modules["feetech_loopback"] = loopback
_spec.loader.exec_module(loopback)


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
