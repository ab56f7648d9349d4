"""Fixtures of the emulated Feetech bus's tests: a bus of six STS3215s and the vendor SDK on its port."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import scservo_sdk as scs

from arm5_pin.hardware.feetech_sim import FeetechBus

#: How long the SDK waits for a status packet (ms). The SDK's own 34 ms (``LATENCY_TIMER * 2 + 2``)
#: is a USB adapter's latency; on a loaded machine the emulated bus's thread may be scheduled
#: later than that. LeRobot patches the same method for its margin (``patch_setPacketTimeout``).
ANSWER_TIMEOUT_MS = 500.0


class PatientPortHandler(scs.PortHandler):
    """The SDK's port handler with a longer wait for status packets (:data:`ANSWER_TIMEOUT_MS`)."""

    def setPacketTimeout(self, packet_length):  # noqa: N802 (the SDK's name)
        self.packet_start_time = self.getCurrentTime()
        self.packet_timeout = self.tx_time_per_byte * packet_length + ANSWER_TIMEOUT_MS


class Sdk:
    """The vendor SDK (``feetech-servo-sdk``) opened on a port: ``port`` and ``packet`` handlers."""

    def __init__(self, port: str) -> None:
        self.port = PatientPortHandler(port)
        assert self.port.openPort(), f"the SDK cannot open {port}"
        assert self.port.setBaudRate(1_000_000)
        self.packet = scs.PacketHandler(0)  # STS: little-endian

    def close(self) -> None:
        self.port.closePort()


@pytest.fixture
def bus() -> Iterator[FeetechBus]:
    """Six servos, IDs 1..6, at the middle (2048), on the real-time clock."""
    with FeetechBus(6) as b:
        yield b


@pytest.fixture
def sdk(bus: FeetechBus) -> Iterator[Sdk]:
    """The vendor SDK on the bus's port."""
    s = Sdk(bus.port)
    yield s
    s.close()


@pytest.fixture
def open_bus():
    """A factory: ``open_bus(*args, **kwargs)`` starts a :class:`FeetechBus` and opens the SDK on it."""
    opened: list[tuple[FeetechBus, Sdk]] = []

    def make(*args, **kwargs) -> tuple[FeetechBus, Sdk]:
        b = FeetechBus(*args, **kwargs)
        b.start()
        s = Sdk(b.port)
        opened.append((b, s))
        return b, s

    yield make
    for b, s in opened:
        s.close()
        b.close()
