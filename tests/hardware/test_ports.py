"""Finding the board: list_ports' real output, the sim entry, VID/PID guesses, --port auto."""

from __future__ import annotations

import json

import pytest
from serial.tools import list_ports as lp

from arm5_pin.cli import main
from arm5_pin.hardware.ports import (
    PortError,
    PortInfo,
    classify,
    list_ports,
    open_bridge,
    resolve_port,
    sim_port,
)


def _port(device: str, vid: int | None, pid: int | None) -> PortInfo:
    guess, arm = classify(vid, pid)
    return PortInfo(device, "", vid, pid, None, None, guess, arm)


def test_classify_genuine_clone_and_other():
    assert classify(0x2341, 0x0042) == ("Arduino Mega 2560", True)
    assert classify(0x2A03, 0x0010) == ("Arduino Mega 2560", True)
    guess, arm = classify(0x1A86, 0x7523)
    assert arm and "CH340" in guess and "?" in guess
    assert classify(0x2341, 0x0043) == ("another Arduino board (PID 0043)", False)  # an Uno
    assert classify(0x046D, 0xC52B) == (None, False)
    assert classify(None, None) == (None, False)


def test_list_ports_matches_pyserial_and_adds_sim():
    real = sorted(p.device for p in lp.comports())
    ports = list_ports()
    assert [p.device for p in ports[:-1]] == real
    assert ports[-1] == sim_port() and ports[-1].device == "sim"
    assert [p.device for p in list_ports(include_sim=False)] == real
    for p, c in zip(ports, sorted(lp.comports(), key=lambda c: c.device), strict=False):
        assert (p.vid, p.pid) == (c.vid, c.pid)
        assert p.arm_board == classify(c.vid, c.pid)[1]


def test_auto_without_a_board_says_why():
    with pytest.raises(PortError, match="no Arduino Mega 2560.*--port sim"):
        resolve_port("auto")  # this machine has no USB board
    assert resolve_port("/dev/ttyACM7") == "/dev/ttyACM7"
    assert resolve_port("sim") == "sim"


def test_auto_picks_the_one_board_and_refuses_several():
    one = [_port("/dev/ttyS0", None, None), _port("/dev/ttyACM0", 0x2341, 0x0042), sim_port()]
    assert resolve_port("auto", one) == "/dev/ttyACM0"
    two = one + [_port("/dev/ttyUSB0", 0x1A86, 0x7523)]
    with pytest.raises(PortError, match="2 possible arm boards.*ttyACM0.*ttyUSB0"):
        resolve_port("auto", two)


def test_cli_ports_json_and_text(capsys):
    assert main(["ports", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [d["device"] for d in data] == [p.device for p in list_ports()]
    assert data[-1]["guess"] == "emulated Mega 2560" and data[-1]["arm_board"]
    assert main(["ports"]) == 0
    out = capsys.readouterr().out
    assert "sim" in out and "emulated Mega 2560" in out


def test_cli_auto_port_error_exit_code(capsys):
    assert main(["jog", "--port", "auto", "--keys", "/dev/null"]) == 2
    assert "no Arduino Mega 2560" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["status", "--port", "auto"],
        ["status", "--port", "auto", "--json"],
        ["send", "--port", "auto", "90", "90", "0", "0", "90", "--deg"],
        ["stream", "--port", "auto", "WAVE"],
        ["calibrate", "--port", "auto", "--joint", "joint1", "--keys", "/dev/null"],
    ],
)
def test_every_port_command_resolves_auto(argv, tmp_path, capsys):
    # this machine has no USB board: every command that takes a port goes through
    # resolve_port and says so, instead of trying to open a device called "auto"
    wave = tmp_path / "wave.csv"
    wave.write_text("t,joint1,joint2,joint3,joint4,joint5\n0,1.5,1.5,0,0,1.5\n0.02,1.5,1.5,0,0,1.5\n")
    argv = [str(wave) if a == "WAVE" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--port auto: no Arduino Mega 2560" in err, err


@pytest.mark.firmware
def test_open_bridge_sim_has_the_servo_model():
    br = open_bridge("sim")
    try:
        assert br.board is not None and br.board.running
        assert "--servo" in br.board.sim_args
        assert br.status().state.name == "DISABLED"
    finally:
        br.close()
    assert br.board is None
