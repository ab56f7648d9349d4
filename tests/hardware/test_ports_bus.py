"""--port auto for bus arms: emulated ports carry their kind, bus adapters (vendor 0x1A86) are candidates."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from serial.tools import list_ports as lp

from arm5_pin.hardware.ports import (
    BUS_ADAPTER_VID,
    PortError,
    PortInfo,
    classify,
    list_ports,
    register_sim,
    resolve_port,
    running_sims,
    sim_port,
    unregister_sim,
)


def _port(device: str, vid: int | None, pid: int | None) -> PortInfo:
    guess, arm = classify(vid, pid)
    return PortInfo(device, "", vid, pid, None, None, guess, arm, bus_adapter=vid == BUS_ADAPTER_VID)


def test_list_ports_marks_the_usb_serial_chips_of_bus_adapters():
    by = {c.device: c for c in lp.comports()}
    for p in list_ports(include_sim=False):
        if p.device in by:
            assert p.bus_adapter == (by[p.device].vid == BUS_ADAPTER_VID)
            assert p.kind is None


def test_auto_on_a_bus_arm_picks_the_one_adapter_and_never_a_mega():
    mega = _port("/dev/ttyACM0", 0x2341, 0x0042)
    ch343 = _port("/dev/ttyACM1", 0x1A86, 0x55D3)  # a CH343 adapter (not a Mega clone's chip)
    ports = [_port("/dev/ttyS0", None, None), mega, ch343, sim_port()]
    assert resolve_port("auto", ports, kind="feetech") == "/dev/ttyACM1"
    assert resolve_port("auto", ports) == "/dev/ttyACM0"
    with pytest.raises(PortError, match="no bus-servo adapter.*1A86.*ttyACM0"):
        resolve_port("auto", [mega, sim_port()], kind="feetech")
    with pytest.raises(PortError, match="2 possible servo buses.*ttyACM1.*ttyUSB0"):
        resolve_port("auto", [*ports, _port("/dev/ttyUSB0", 0x1A86, 0x7523)], kind="feetech")
    with pytest.raises(ValueError, match="kind"):
        resolve_port("auto", ports, kind="dynamixel")


def test_registered_emulated_ports_carry_their_kind(tmp_path: Path, monkeypatch):
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    mega_pty, bus_pty = tmp_path / "pty-mega", tmp_path / "pty-bus"
    mega_pty.touch()
    bus_pty.touch()
    a = register_sim(str(mega_pty), pid=os.getpid())  # the two entries need two processes' ids
    b = register_sim(str(bus_pty), pid=os.getppid(), kind="feetech")
    try:
        sims = {p.device: p for p in running_sims()}
        assert sims[str(mega_pty)].kind == "mega" and sims[str(mega_pty)].arm_board
        assert sims[str(bus_pty)].kind == "feetech" and not sims[str(bus_pty)].arm_board
        assert sims[str(bus_pty)].bus_adapter and "Feetech" in sims[str(bus_pty)].description
        ports = [p for p in list_ports(include_sim=False) if p.emulated]  # no real adapter on this machine
        assert resolve_port("auto", ports) == str(mega_pty)
        assert resolve_port("auto", ports, kind="feetech") == str(bus_pty)
    finally:
        unregister_sim(a)
        unregister_sim(b)
    with pytest.raises(ValueError, match="kind"):
        register_sim(str(bus_pty), kind="bus")
