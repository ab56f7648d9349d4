"""The first enabled move on the emulated board: the remembered pose (EEPROM) across a restart of
the board, one joint at a time, the warning and question before a move from an unknown pose, a
refused handshake that changes nothing, and finding a running ``arm5 sim``.

Everything is timed by the board's clock (its uptime, the pin trace's cycle counter) or waited
for by its state (flags ``MOVING`` and ``SAVING``), never by the host's clock.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from arm5_pin.cli import main
from arm5_pin.hardware.bridge import BridgeInputError, NakError, ServoBridge
from arm5_pin.hardware.emulator import EmulatedBoard
from arm5_pin.hardware.ports import list_ports, resolve_port, running_sims
from arm5_pin.hardware.protocol import (
    Command,
    ErrorCode,
    Flag,
    PoseSource,
    State,
    encode_frame,
    hello_data,
    move_data,
)
from arm5_pin.hardware.servo import ServoMap

pytestmark = pytest.mark.firmware

PINS = [2, 3, 5, 6, 7]  # joint1..joint5
SERVO = ServoMap.default()
A = np.radians([40.0, 120.0, -30.0, 50.0, 150.0])
B = np.radians([120.0, 60.0, 30.0, -40.0, 30.0])


def _exchange(br: ServoBridge, wire: bytes, timeout: float = 20.0):
    """Send raw bytes and return the first reply frame (waited for by its arrival)."""
    br.send_raw(wire)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for item in br.read_frames(0.05):
            if not isinstance(item, Exception):
                return item
    raise AssertionError("no reply")


def test_a_hello_of_another_version_changes_nothing_on_the_board(tmp_path):
    with EmulatedBoard(max_seconds=600) as board, ServoBridge(board.port, timeout=1.0) as br:
        br.enable()
        br.move_to(A, 0.0)
        br.wait_settled()
        old = encode_frame(100, Command.MOVE, move_data([int(t) for t in SERVO.ticks(B)], 0))
        assert _exchange(br, old).cmd == Command.MOVE | 0x80
        newer = encode_frame(101, Command.MOVE, move_data([int(t) for t in SERVO.ticks(A)], 0))
        assert _exchange(br, newer).cmd == Command.MOVE | 0x80
        st = br.wait_settled_status()
        assert st.pulse_us == pytest.approx(SERVO.pulse_us(A), abs=0.5)
        # another host of protocol 2 says HELLO with seq 50: it gets the version and the joint
        # count, and the board's sequence window stays where it was
        reply = _exchange(br, encode_frame(50, Command.HELLO, hello_data(2)))
        assert reply.seq == 50 and reply.data == bytes([3, 5])
        # so the old MOVE (seq 100, 51 ahead of that HELLO) is still stale and moves nothing
        nak = _exchange(br, old)
        assert nak.cmd == 0xFF and nak.data[1] == ErrorCode.STALE
        # the retry of the last applied frame is still answered from the cache, not applied again
        before = br.status()
        assert _exchange(br, newer).cmd == Command.MOVE | 0x80
        st = br.wait_board_time(0.1)
        assert st.duplicates == before.duplicates + 1
        assert st.pulse_us == pytest.approx(SERVO.pulse_us(A), abs=0.5)


def _first_pulses(board: EmulatedBoard, after: float) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    tr = board.pulses()
    out = {}
    for p in PINS:
        t, w = tr.on(p)
        out[p] = (t[t > after], w[t > after])
    return out


def test_the_pose_is_remembered_across_a_restart_and_the_first_move_ramps_from_it(tmp_path):
    ee = tmp_path / "board.eeprom"
    with EmulatedBoard(max_seconds=600, eeprom=ee) as board, ServoBridge(board.port, timeout=1.0) as br:
        assert br.pose().source == PoseSource.UNKNOWN  # an erased EEPROM
        br.enable()
        br.move_to(A, 0.0)
        br.wait_settled()
        br.disable()
        st = br.wait_settled_status()  # flag SAVING: the record is written
        assert st.flags & Flag.REMEMBERED and st.state == State.DISABLED
        pose = br.pose()
        assert pose.source == PoseSource.REMEMBERED and pose.pulse_us == pytest.approx(SERVO.pulse_us(A), abs=0.5)
        br.wait_board_time(0.1)  # the harness writes the file within 50 ms of board time
    assert ee.stat().st_size == 4096 and ee.read_bytes()[0] == 0xA5
    # the board starts again (a power cycle): ENABLE + MOVE ramps from A to B in 2 s
    with EmulatedBoard(max_seconds=600, eeprom=ee) as board, ServoBridge(board.port, timeout=1.0) as br:
        st = br.status()
        assert st.flags & Flag.REMEMBERED and not st.outputs_on
        assert br.pose().pulse_us == pytest.approx(SERVO.pulse_us(A), abs=0.5)
        t0 = br.status().uptime
        br.enable()
        br.move_to(B, 2.0)
        br.wait_settled()
        br.wait_board_time(0.1)
        pulses = _first_pulses(board, t0)
    a, b = SERVO.pulse_us(A), SERVO.pulse_us(B)
    for j, p in enumerate(PINS):
        t, w = pulses[p]
        assert abs(w[0] - a[j]) <= 1.5, f"{SERVO.names[j]} started at {w[0]:.1f} us, remembered {a[j]:.1f}"
        assert abs(w[-1] - b[j]) <= 1.5
        # a ramp over 2 s of board time: half-way after 1 s, never a step above the speed limit
        half = w[np.searchsorted(t, t[0] + 1.0)]
        assert abs(half - (a[j] + b[j]) / 2) <= 0.06 * abs(b[j] - a[j]), (j, half)
        steps = np.abs(np.diff(w))  # one pulse per 20 ms period: 100 steps, each within the trace's 1 us
        assert steps.max() <= abs(b[j] - a[j]) / 100 + 1.5, (j, steps.max())
        done = t[np.flatnonzero(np.abs(w - b[j]) <= 1.5)[0]]
        assert 1.9 <= done - t[0] <= 2.1
    # without the file the board knows nothing
    with EmulatedBoard(max_seconds=600) as board, ServoBridge(board.port, timeout=1.0) as br:
        assert br.pose().source == PoseSource.UNKNOWN and not br.status().flags & Flag.REMEMBERED


def test_a_held_pose_is_saved_and_an_emergency_stop_forgets_it(tmp_path):
    with EmulatedBoard(max_seconds=600) as board, ServoBridge(board.port, timeout=1.0) as br:
        br.enable()
        br.move_to(A, 0.0)
        st = br.wait_settled_status()
        assert not st.flags & Flag.REMEMBERED  # not held for a second yet
        st = br.wait_board_time(1.2)
        st = br.wait_settled_status()
        assert st.flags & Flag.REMEMBERED and br.pose().source == PoseSource.COMMANDED
        br.estop()
        st = br.wait_settled_status()
        assert not st.flags & Flag.REMEMBERED and br.pose().source == PoseSource.UNKNOWN


def test_one_joint_at_a_time(tmp_path):
    ee = tmp_path / "board.eeprom"
    with EmulatedBoard(max_seconds=600, eeprom=ee) as board:
        with ServoBridge(board.port, timeout=1.0) as br:
            br.enable()
            br.move_to(A, 0.0)
            br.wait_settled()
            br.disable()
            br.wait_settled()
            with pytest.raises(NakError, match="NOT_ENABLED"):
                br.enable_joints([0])
            br.enable()
            with pytest.raises(BridgeInputError, match="joints"):
                br.enable_joints([5])
            t0 = br.status().uptime
        assert main(["send", "--port", board.port, *map(str, np.degrees(B)), "--deg", "--one-by-one"]) == 0
        with ServoBridge(board.port, timeout=1.0) as br:
            assert br.wait_board_time(0.1).pulse_us == pytest.approx(SERVO.pulse_us(B), abs=0.5)
        pulses = _first_pulses(board, t0)
    a, b = SERVO.pulse_us(A), SERVO.pulse_us(B)
    starts, ends = [], []
    for j, p in enumerate(PINS):
        t, w = pulses[p]
        # each joint switched on where it was remembered (or one 20 ms step of its 1 s ramp on)
        assert abs(w[0] - a[j]) <= abs(b[j] - a[j]) / 50 + 1.5, (j, w[0], a[j])
        starts.append(t[0])
        ends.append(t[np.flatnonzero(np.abs(w - b[j]) <= 1.5)[0]])
    # joint k+1 gets its first pulse only once joint k has arrived (its last ramp pulse)
    for k in range(len(PINS) - 1):
        assert starts[k + 1] >= ends[k], (k, starts, ends)


def test_send_warns_and_asks_before_a_move_from_an_unknown_pose(capsys, monkeypatch):
    # a board that is not a registered `arm5 sim` counts as a real port: the question is asked,
    # and with no terminal to ask (stdin is not a tty under pytest) the answer is no
    with EmulatedBoard(max_seconds=600) as board:
        args = ["send", "--port", board.port, "90", "90", "0", "0", "90", "--deg", "--duration", "0.5"]
        monkeypatch.setattr(sys, "stdin", open(os.devnull))  # noqa: SIM115
        assert main(args) == 2
        err = capsys.readouterr().err
        assert "does not know where the arm is" in err and "--yes" in err and "nothing moved" in err
        with ServoBridge(board.port, timeout=1.0) as br:
            st = br.status()
            assert st.state == State.DISABLED and not st.outputs_on
        assert main([*args, "--yes"]) == 0
        err = capsys.readouterr().err
        assert "warning: the board does not know where the arm is" in err
        with ServoBridge(board.port, timeout=1.0) as br:
            br.wait_settled()
            assert br.pose().source == PoseSource.COMMANDED
        # now the board holds a pose: no warning, the move ramps from it
        assert main(["send", "--port", board.port, "80", "90", "0", "0", "90", "--deg", "--duration", "0.5"]) == 0
        err = capsys.readouterr().err
        assert "warning" not in err and "ramping from the pose the board holds: 90.0 90.0 0.0 0.0 90.0 deg" in err
    # `--port sim` (the emulated board) goes on after the warning
    assert main(["send", "--port", "sim", "90", "90", "0", "0", "90", "--deg", "--duration", "0.2"]) == 0
    assert "warning: the board does not know" in capsys.readouterr().err


def _start_cli_sim(tmp_path: Path, env: dict[str, str], *extra: str) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "arm5_pin.cli", "sim", "--seconds", "300", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    assert proc.stdout is not None
    port = proc.stdout.readline().strip()
    assert port.startswith("/dev/"), proc.stderr.read() if proc.poll() is not None else port
    # the entry is written before the port is printed
    return proc, port


def test_ports_lists_a_running_sim_and_auto_finds_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    env = {**os.environ, "XDG_RUNTIME_DIR": str(tmp_path)}
    assert running_sims() == []
    proc, port = _start_cli_sim(tmp_path, env, "--eeprom", str(tmp_path / "ee.bin"))
    try:
        assert [p.device for p in running_sims()] == [port]
        assert resolve_port("auto") == port
        assert main(["ports", "--json"]) == 0
        data = json.loads(capsys.readouterr().out)
        assert main(["ports"]) == 0
        cap = capsys.readouterr()
        rows = [d for d in data if d["device"] == port]
        assert len(rows) == 1 and rows[0]["arm_board"] and rows[0]["emulated"]
        assert port in cap.out and "arm5 sim" in cap.out
        boards = [d for d in data if d["arm_board"] and d["device"] != "sim"]
        assert f"{len(boards)} arm board(s): {len(boards) - 1} plugged in, 1 emulated (arm5 sim)" in cap.err
        if len(boards) == 1:
            assert f"--port auto picks {port}" in cap.err
        # a command with --port auto talks to it
        assert main(["status", "--port", "auto"]) == 0
        assert "state DISABLED" in capsys.readouterr().out
    finally:
        proc.send_signal(signal.SIGINT)  # Ctrl-C: the command removes its entry
        proc.wait(timeout=60)
    assert running_sims() == [] and not list(tmp_path.glob("arm5-pin-sims/*.json"))
    assert [p.device for p in list_ports()][-1] == "sim"


@pytest.mark.slow
def test_the_host_refuses_an_older_firmware_and_says_what_to_do(tmp_path):
    """The firmware of the commit before protocol 3, built from git and run on the emulated board."""
    from arm5_pin.hardware.bridge import VersionMismatchError
    from arm5_pin.hardware.emulator import _build_lock, cache_root, core_dir

    root = Path(__file__).resolve().parents[2]
    old = "e5c8b08"  # protocol 2
    src = tmp_path / "firmware"
    for name in subprocess.run(
        ["git", "-C", str(root), "ls-tree", "-r", "--name-only", old, "firmware/"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split():
        text = subprocess.run(["git", "-C", str(root), "show", f"{old}:{name}"], capture_output=True, check=True).stdout
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(text)
    with _build_lock(cache_root()):  # the cache's core is shared with every other build
        proc = subprocess.run(
            ["make", "-C", str(src), "-s", "firmware", f"CORE_BUILD={core_dir()}"], capture_output=True, text=True
        )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    with EmulatedBoard(max_seconds=300, firmware=src / "build/arm5_servo.elf") as board:
        with pytest.raises(VersionMismatchError) as exc:
            ServoBridge(board.port, timeout=1.0)
        msg = str(exc.value)
        assert "older firmware (protocol version 2" in msg and "make -C firmware upload" in msg
        assert "nothing that moves the arm was sent" in msg


def test_jog_and_stream_warn_before_a_first_pose_the_board_cannot_ramp_to(tmp_path, capsys, monkeypatch):
    keys = tmp_path / "keys.txt"
    keys.write_text("0 w down\n0.1 w up\n")
    wave = tmp_path / "wave.csv"
    wave.write_text("t,joint1,joint2,joint3,joint4,joint5\n0,1.5,1.5,0,0,1.5\n0.02,1.5,1.5,0,0,1.5\n")
    monkeypatch.setattr(sys, "stdin", open(os.devnull))  # noqa: SIM115
    with EmulatedBoard(max_seconds=600) as board:
        for argv in (
            ["jog", "--port", board.port, "--keys", str(keys), "--start", "90", "60", "-30", "45", "90"],
            ["stream", "--port", board.port, str(wave)],
        ):
            assert main(argv) == 2, argv
            err = capsys.readouterr().err
            assert "does not know where the arm is" in err and "--yes" in err
            with ServoBridge(board.port, timeout=1.0) as br:
                assert not br.status().outputs_on  # nothing moved
        assert main([*argv, "--yes"]) == 0
        assert "warning: the board does not know" in capsys.readouterr().err
