"""The real firmware on the emulated ATmega2560, driven through the serial bridge.

The fixture builds the firmware and the libsimavr harness (``make -C firmware``) and starts
the emulated board; pulses are measured on the pin trace by the simulated 16 MHz clock.
"""

from __future__ import annotations

import os
import pty
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arm5_pin.description.params import ArmParams
from arm5_pin.hardware.bridge import (
    BridgeInputError,
    NakError,
    NoAnswerError,
    PortClosedError,
    PortNotFoundError,
    ServoBridge,
    StreamError,
    VersionMismatchError,
)
from arm5_pin.hardware.emulator import EmulatedBoard
from arm5_pin.hardware.protocol import (
    PROTOCOL_VERSION,
    Command,
    ErrorCode,
    Flag,
    Frame,
    State,
    encode_frame,
    hello_data,
    move_data,
    parse_status,
    stream_data,
)
from arm5_pin.hardware.servo import ServoMap, ServoRangeError

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.firmware

PINS = [2, 3, 5, 6, 7]  # joint1..joint5
PERIOD = 0.020


@pytest.fixture(scope="module")
def board():
    b = EmulatedBoard(max_seconds=900)
    b.start()
    yield b
    b.close()


@pytest.fixture
def bridge(board):
    br = ServoBridge(board.port, timeout=1.0)
    _reset(br)
    yield br
    br.close()


def _reset(br: ServoBridge) -> None:
    """A new conversation (HELLO restarts the board's sequence window), then back to the
    power-on state: outputs off, disabled, pose unknown."""
    br.request(Command.HELLO, hello_data())
    br.estop()
    br.enable()
    br.disable()


def _wait_pulses(board: EmulatedBoard, after: float, count: int = 3, timeout: float = 2.0):
    """The trace once every servo pin has ``count`` pulses that rose after ``after`` (s, board time).

    Waits on the board's clock: fails once ``timeout`` s of board time have passed after
    ``after`` without them (the wall-clock bound only catches an emulator that stopped).
    """
    wall_end = time.monotonic() + 600.0
    while True:
        now = board.board_time()
        tr = board.pulses()
        if all((tr.on(p)[0] > after).sum() >= count for p in PINS):
            return tr
        if now > after + timeout or time.monotonic() > wall_end:
            raise AssertionError(f"the servo pins did not pulse within {timeout:g} s of board time")
        time.sleep(0.01)


def _wait_board(board: EmulatedBoard, seconds: float) -> None:
    """Wait until the board's own clock has advanced by ``seconds`` (s), however slowly it runs."""
    end = board.board_time() + seconds
    wall_end = time.monotonic() + 600.0
    while board.board_time() < end:
        assert time.monotonic() < wall_end, "the emulated board's clock stopped"
        time.sleep(0.005)


def test_handshake_reports_version_and_limits(bridge) -> None:
    info = bridge.info
    assert info.protocol_version == PROTOCOL_VERSION == 3 and info.n_joints == 5
    assert info.firmware_version == (1, 2)
    assert info.baud == 115200 and info.watchdog == pytest.approx(0.25)
    assert info.period == pytest.approx(0.020)
    assert [j.min_us for j in info.joints] == [500.0] * 5
    assert [j.max_us for j in info.joints] == [2500.0] * 5


def test_outputs_stay_off_until_enabled_and_posed(bridge, board) -> None:
    st0 = bridge.status()
    assert st0.state == State.DISABLED and not st0.outputs_on
    with pytest.raises(NakError) as info:
        bridge.move_to(np.radians([90, 90, 0, 0, 90]), 0.0)
    assert info.value.code == ErrorCode.NOT_ENABLED
    bridge.enable()
    t = bridge.status().uptime
    _wait_board(board, 0.3)
    tr = board.pulses()
    assert not any((tr.on(p)[0] > t).any() for p in PINS), "pulses before a pose was sent"


def test_commanded_angle_gives_calibrated_pulse(bridge, board) -> None:
    q = np.radians([30.0, 120.0, -45.0, 60.0, 170.0])
    expected = ServoMap.default().pulse_us(q)
    bridge.enable()
    bridge.move_to(q, 0.0)
    t = bridge.status().uptime
    tr = _wait_pulses(board, t + PERIOD)
    for p, want in zip(PINS, expected, strict=True):
        rise, width = tr.on(p)
        w = width[rise > t + PERIOD]
        # the pulse width within 1 us; single edges in the trace jitter by up to ~1 us
        # (simavr runs timer events between instructions), so every pulse within 2 us
        assert abs(np.median(w) - want) <= 1.0, (p, w[:5], want)
        assert np.abs(w - want).max() <= 2.0, (p, w[:5], want)
        assert np.median(np.diff(rise[rise > t])) == pytest.approx(0.020, abs=2e-6)


@pytest.mark.slow
def test_first_pulses_after_enabling_are_the_pose_at_any_phase(bridge, board) -> None:
    # with no pose remembered, the first pose goes into the compare registers before the
    # outputs connect, whatever the phase of the period the frame arrives in: the first pulse is the pose, never a
    # stale or zero-width one. Each cycle's pulses form one run (the outputs are off between
    # cycles), so the trace is read by its own clock alone.
    rng = np.random.default_rng(3)
    servo = ServoMap.default()
    wants = []
    t0 = bridge.status().uptime
    for k in range(20):
        q = np.radians([20.0 + 7 * k, 90.0, 0.0, 0.0, 90.0])
        bridge.disable()
        bridge.wait_board_time(3 * PERIOD)  # the outputs go off at the end of the period: let them
        bridge.estop()  # the outputs are off already; forgets the remembered pose: none to ramp from
        bridge.enable()
        _wait_board(board, float(rng.uniform(0.0, 0.03)))  # a random phase of the board's period
        bridge.move_to(q, 0.0)
        wants.append(servo.pulse_us(q)[0])
        bridge.wait_board_time(3 * PERIOD)
    bridge.disable()
    tr = _wait_pulses(board, bridge.status().uptime - 2 * PERIOD, count=0)
    rise, width = tr.on(PINS[0])
    rise, width = rise[rise > t0], width[rise > t0]
    runs = np.split(width, np.flatnonzero(np.diff(rise) > 1.5 * PERIOD) + 1)
    assert len(runs) == len(wants), [len(r) for r in runs]
    for run, want in zip(runs, wants, strict=True):
        assert len(run) >= 2 and np.abs(run - want).max() <= 2.0, (want, run.round(1))


def test_move_is_ramped_within_the_speed_limit(bridge, board) -> None:
    bridge.enable()
    bridge.move_to(np.radians([10, 90, 0, 0, 90]), 0.0)
    t = bridge.status().uptime
    bridge.move_to(np.radians([170, 90, 0, 0, 90]), 0.0)  # as fast as allowed
    _wait_board(board, 1.5)
    tr = _wait_pulses(board, t + 0.5, count=10)
    rise, width = tr.on(2)
    w = width[rise > t]
    steps = np.diff(w)
    limit = bridge.info.joints[0].max_speed_us_s * PERIOD
    assert steps.max() <= limit + 1.0 and steps.max() > 0.5 * limit
    assert w[-1] == pytest.approx(ServoMap.default().pulse_us(np.radians([170, 90, 0, 0, 90]))[0], abs=1.0)


def test_stream_5s_at_50hz_arrives_complete_and_is_followed(bridge, board) -> None:
    servo = ServoMap.default()
    t = np.arange(250) * 0.02
    s = 0.5 - 0.5 * np.cos(np.pi * t / t[-1])  # 0 -> 1, monotone
    q0, q1 = np.radians([60, 60, -30, -30, 60]), np.radians([120, 130, 30, 40, 150])
    q = q0 + s[:, None] * (q1 - q0)
    bridge.enable()
    bridge.move_to(q[0], 0.0)  # at the board's speed limit: a ramp, from wherever the last test left it
    before = bridge.wait_settled_status()  # the ramp has ended: from here joint1's pulses only rise
    report = bridge.stream((t, q), 50.0)
    _wait_board(board, 0.3)
    after = bridge.status()
    assert report.setpoints == 250
    assert after.stream_setpoints - before.stream_setpoints == 250
    assert after.stream_gaps == before.stream_gaps
    assert after.duplicates - before.duplicates == report.retries
    assert after.watchdog_trips == before.watchdog_trips
    assert after.pulse_us == pytest.approx(tuple(servo.pulse_us(q[-1])), abs=0.5)

    tr = board.pulses()
    p0, p1 = servo.pulse_us(q0), servo.pulse_us(q1)
    rise1, w1 = tr.on(PINS[0])
    sel = (rise1 > before.uptime) & (rise1 < after.uptime)
    rise1, w1 = rise1[sel], w1[sel]
    # a pulse every 20 ms of board time while streaming (the emulator may run far slower than
    # real time on a loaded machine, so the count follows the board's clock, not the wall's)
    streamed_s = after.uptime - before.uptime - 0.3  # board seconds, less (at most) the pause after it
    assert len(rise1) >= max(10, min(50, 0.9 * 50 * streamed_s))
    assert np.all(np.diff(w1) >= -1.0), "joint1 does not follow the monotone trajectory"
    s1 = (w1 - p0[0]) / (p1[0] - p0[0])  # progress along the path, from joint1
    for j in range(1, 5):
        rise, w = tr.on(PINS[j])
        k = np.searchsorted(rise, rise1)
        k = np.clip(k, 0, len(rise) - 1)
        close = np.abs(rise[k] - rise1) < 0.002  # the same PWM period
        sj = (w[k] - p0[j]) / (p1[j] - p0[j])
        tol = 1.5 / abs(p1[j] - p0[j]) + 1.5 / abs(p1[0] - p0[0])
        assert np.abs(sj[close] - s1[close]).max() <= tol, f"joint{j + 1} leaves the path"


def test_watchdog_holds_when_the_stream_stalls(bridge, board) -> None:
    q = np.tile(np.radians([90, 90, 0, 0, 90]), (20, 1))
    q[:, 0] += np.radians(np.linspace(0, 10, 20))
    bridge.enable()
    bridge.move_to(q[0], 0.0)
    before = bridge.status()
    for k in range(20):  # a stream that stops without STOP, one setpoint per 20 ms of the board's clock
        bridge._stream_index += 1
        bridge.request(
            Command.STREAM, stream_data(bridge._stream_index, 20, [int(x) for x in bridge.servo.ticks(q[k])])
        )
        _wait_board(board, PERIOD)
    st1 = bridge.status()
    assert st1.flags & Flag.STREAMING
    st2 = bridge.status()
    while st2.watchdog_trips == before.watchdog_trips and st2.uptime < st1.uptime + 1.0:  # 4 watchdog times
        st2 = bridge.wait_board_time(0.01)
    assert st2.watchdog_trips == before.watchdog_trips + 1
    assert st2.flags & Flag.WATCHDOG and not st2.flags & Flag.STREAMING
    assert st2.outputs_on, "watchdog_action = hold keeps the pulses"
    stall = st2.uptime - st1.uptime
    assert stall >= 0.25 - 0.03
    t = st2.uptime
    tr = _wait_pulses(board, t, count=3)
    rise, w = tr.on(2)
    assert np.allclose(w[rise > t], st2.pulse_us[0], atol=1.0)


def test_emergency_stop_cuts_pulses_within_one_period(bridge, board) -> None:
    bridge.enable()
    bridge.move_to(np.radians([90, 90, 0, 0, 90]), 0.0)
    t = bridge.status().uptime
    _wait_pulses(board, t, count=3)
    bridge.estop()
    st = bridge.status()
    assert st.state == State.ESTOP and not st.outputs_on
    _wait_board(board, 0.3)
    tr = board.pulses()
    t_estop = tr.delimiters[tr.delimiters < st.uptime + 0.05][-2]  # the ESTOP frame, before STATUS
    for p in PINS:
        rise, width = tr.on(p)
        assert (rise < t_estop).any()
        last_end = (rise + width * 1e-6).max()
        assert last_end <= t_estop + PERIOD, f"pin {p} pulsed {last_end - t_estop:.4f} s after ESTOP"
        assert not (rise > t_estop + PERIOD).any()
    with pytest.raises(NakError) as info:
        bridge.move_to(np.radians([90, 90, 0, 0, 90]), 0.0)
    assert info.value.code == ErrorCode.ESTOPPED
    bridge.enable()  # the explicit re-enable
    bridge.move_to(np.radians([90, 90, 0, 0, 90]), 0.0)
    t = bridge.status().uptime
    assert bridge.status().outputs_on
    tr = _wait_pulses(board, t - 0.005, count=3)
    for p in PINS:  # the pulses restart whole, although the stop cut one short
        rise, width = tr.on(p)
        assert np.abs(width[rise > t - 0.005] - 1500.0).max() <= 2.0


def _sessions() -> list[tuple[str, list[tuple[bytes, bytes]]]]:
    out, name, steps, sent = [], None, [], b""
    for line in (ROOT / "firmware/protocol/vectors.txt").read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "session":
            name, steps = parts[1], []
        elif parts[0] == ">":
            sent = b"" if parts[1] == "-" else bytes.fromhex(parts[1])
        elif parts[0] == "<":
            steps.append((sent, b"" if parts[1] == "-" else bytes.fromhex(parts[1])))
        elif parts[0] == "end":
            out.append((name, steps))
    return out


def test_shared_session_vectors_on_the_board(bridge) -> None:
    """Bad CRCs, truncated and oversize frames, garbage: the exact NAKs (or silence) of the spec."""
    for name, steps in _sessions():
        _reset(bridge)
        # a HELLO with seq 0 clears the retry cache and starts the sequence window below the
        # sessions' seqs, as on a freshly reset board
        assert _exchange(bridge, encode_frame(0, Command.HELLO, hello_data())).seq == 0
        for sent, want in steps:
            bridge.send_raw(sent)
            if want:
                got = _read_exact(bridge, len(want))
            else:
                frames = bridge.read_frames(0.35)
                got = b"".join(encode_frame(f.seq, f.cmd, f.data) for f in frames if isinstance(f, Frame))
            assert got == want, f"session {name}: sent {sent.hex()}, got {got.hex()}, expected {want.hex()}"
    _reset(bridge)


def _exchange(bridge: ServoBridge, wire: bytes, timeout: float = 3.0) -> Frame:
    """Send raw frame bytes and return the first frame that comes back."""
    bridge.send_raw(wire)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        frames = [f for f in bridge.read_frames(0.05) if isinstance(f, Frame)]
        if frames:
            return frames[0]
    raise AssertionError(f"no reply to {wire.hex()}")


def _raw_session(bridge: ServoBridge) -> None:
    """Start a raw conversation at seq 0 and enable (seq 1); the caller continues from seq 2."""
    _reset(bridge)
    _exchange(bridge, encode_frame(0, Command.HELLO, hello_data()))
    assert _exchange(bridge, encode_frame(1, Command.ENABLE)).cmd == Command.ENABLE | 0x80


def _raw_status(bridge: ServoBridge, seq: int):
    return parse_status(_exchange(bridge, encode_frame(seq & 0xFF, Command.STATUS)).data)


def _ticks(q) -> list[int]:
    return [int(t) for t in ServoMap.default().ticks(np.radians(q))]


def test_a_retry_after_a_status_gets_its_own_reply(bridge) -> None:
    """MOVE seq 60, STATUS seq 61, the MOVE again: the MOVE's ACK comes back, not the STATUS."""
    _raw_session(bridge)
    move = encode_frame(60, Command.MOVE, move_data(_ticks([90, 90, 0, 0, 90]), 0))
    first = _exchange(bridge, move)
    st = _raw_status(bridge, 61)
    again = _exchange(bridge, move)
    assert first == again == Frame(60, Command.MOVE | 0x80, bytes([State.ACTIVE]))
    assert _raw_status(bridge, 62).duplicates == st.duplicates + 1


def test_a_retry_after_a_refused_frame_is_not_applied_twice(bridge) -> None:
    """STREAM seq 80, a frame that draws a NAK, STREAM seq 80 again: one setpoint applied."""
    _raw_session(bridge)
    st0 = _raw_status(bridge, 2)
    s80 = encode_frame(80, Command.STREAM, stream_data(1, 20, _ticks([90, 90, 0, 0, 90])))
    assert _exchange(bridge, s80).cmd == Command.STREAM | 0x80
    bad = list(_ticks([90, 90, 0, 0, 90]))
    bad[2] = 0
    assert _exchange(bridge, encode_frame(81, Command.MOVE, move_data(bad, 0))).cmd == 0xFF
    assert _exchange(bridge, s80).cmd == Command.STREAM | 0x80
    st = _raw_status(bridge, 82)
    assert st.stream_setpoints == st0.stream_setpoints + 1
    assert st.duplicates == st0.duplicates + 1


def test_stale_frames_never_move_the_arm(bridge, board) -> None:
    """MOVE seq 70, MOVE seq 71, seq 70 again: refused, the arm stays; STREAM indices 10, 11,
    12, 11, 12: the last two are refused."""
    _raw_session(bridge)
    m70 = encode_frame(70, Command.MOVE, move_data(_ticks([60, 90, 0, 0, 90]), 0))
    assert _exchange(bridge, m70).cmd == Command.MOVE | 0x80
    assert _exchange(bridge, encode_frame(71, Command.MOVE, move_data(_ticks([90, 90, 0, 0, 90]), 0))).data == b"\x02"
    nak = _exchange(bridge, m70)
    assert nak.cmd == 0xFF and nak.data == bytes([Command.MOVE, ErrorCode.STALE, 0])
    seq = 72
    t0 = _raw_status(bridge, seq).uptime
    st = _raw_status(bridge, seq + 1)
    while st.uptime < t0 + 0.5:  # by the board's clock: a stale MOVE would ramp joint1 back within 0.1 s
        seq += 1
        st = _raw_status(bridge, seq + 1)
        time.sleep(0.05)
    assert st.pulse_us[0] == pytest.approx(1500.0, abs=0.5) and st.stale_frames >= 1
    before = st
    seq += 2
    for k, index in enumerate([10, 11, 12, 11, 12]):
        q = [90 + index, 90, 0, 0, 90]
        reply = _exchange(bridge, encode_frame((seq + k) & 0xFF, Command.STREAM, stream_data(index, 20, _ticks(q))))
        if k < 3:
            assert reply.cmd == Command.STREAM | 0x80
        else:
            assert reply.data == bytes([Command.STREAM, ErrorCode.STALE_INDEX, 0])
    st = _raw_status(bridge, seq + 5)
    assert st.stream_setpoints - before.stream_setpoints == 3
    assert st.stale_frames - before.stale_frames == 2 and st.stream_index == 12
    _exchange(bridge, encode_frame((seq + 6) & 0xFF, Command.STOP, b"\x00"))


def _read_exact(bridge: ServoBridge, n: int, timeout: float = 3.0) -> bytes:
    s = bridge._port()
    s.timeout = timeout
    data = s.read(n)
    s.timeout = bridge.timeout
    return data


@settings(max_examples=25)
@given(st.binary(min_size=1, max_size=200))
def test_random_bytes_never_break_the_link(board, data: bytes) -> None:
    with ServoBridge(board.port, timeout=1.0) as br:
        before = br.status()
        br.send_raw(data + b"\x00")
        replies = br.read_frames(0.15)
        assert all(isinstance(f, Frame) and f.cmd == 0xFF for f in replies), replies  # NAKs or silence
        br.send_raw(data)  # garbage without a delimiter: the next frame is damaged, then retried
        st = br.status()
        assert st.state == before.state or before.state == State.ACTIVE
        assert st.rx_frames >= before.rx_frames + 1
        assert board.running


def test_nothing_invalid_is_sent(bridge) -> None:
    bridge.enable()
    before = bridge.status().rx_frames
    for q in ([np.nan, 1, 0, 0, 1], [1, 1, 0, 0, 4.0], [1, 1, 0, 0]):
        with pytest.raises(ServoRangeError):
            bridge.move_to(q, 1.0)
    with pytest.raises(BridgeInputError, match="duration"):
        bridge.move_to([1, 1, 0, 0, 1], float("nan"))
    with pytest.raises(StreamError, match="rate_hz.*watchdog"):  # 2 Hz: 500 ms between setpoints
        bridge.stream((np.arange(3) * 0.5, np.array([[1, 1, 0, 0, 1]] * 3)), rate_hz=2.0)
    with pytest.raises(StreamError, match="trajectory"):
        bridge.stream("not a trajectory")
    with pytest.raises(ServoRangeError):
        bridge.stream((np.arange(3) * 0.02, np.array([[1, 1, 0, 0, 1], [1, 1, 0, 0, 1], [1, 1, 9, 0, 1]])))
    fast = np.array([[1, 1, 0, 0, 1], [1, 1.2, 0, 0, 1], [1, 1.2, 0, 0, 1]])  # 0.2 rad in 20 ms
    with pytest.raises(StreamError, match="joint2.*rad/s"):
        bridge.stream((np.arange(3) * 0.02, fast))
    with pytest.raises(StreamError, match="times"):
        bridge.stream((np.array([0.0, 0.0]), np.array([[1, 1, 0, 0, 1], [1, 1, 0, 0, 1]])))
    assert bridge.status().rx_frames == before + 1  # only the STATUS itself


def test_description_mismatch_is_a_version_error(board) -> None:
    text = (ROOT / "src/arm5_pin/data/arm5.toml").read_text()
    text = text.replace("upper_deg = 180.0", "upper_deg = 170.0", 1)
    with pytest.raises(VersionMismatchError, match="joint1"):
        ServoBridge(board.port, ArmParams.from_toml(text))


def test_closed_missing_and_silent_ports_give_clear_errors(board) -> None:
    br = ServoBridge(board.port)
    br.close()
    with pytest.raises(PortClosedError, match="closed"):
        br.status()
    with pytest.raises(PortNotFoundError, match="does not exist"):
        ServoBridge("/dev/arm5-no-such-port")
    master, slave = pty.openpty()  # a port with nothing behind it
    try:
        t = time.monotonic()
        with pytest.raises(NoAnswerError, match="HELLO"):
            ServoBridge(os.ttyname(slave), timeout=0.2, retries=1, connect_timeout=0.4)
        assert time.monotonic() - t < 2.0
    finally:
        os.close(master)
        os.close(slave)


def test_stream_accepts_a_trajectory(bridge, board) -> None:
    from arm5_pin.trajectory import plan_move

    q0, q1 = np.radians([90, 90, 0, 0, 90]), np.radians([100, 80, 10, -10, 90])
    bridge.enable()
    bridge.move_to(q0, 0.0)
    before = bridge.status()
    report = bridge.stream(plan_move(q0, q1, profile="quintic", duration=0.5), rate_hz=100.0)
    _wait_board(board, 0.2)
    st = bridge.status()
    assert report.setpoints == 51 == st.stream_setpoints - before.stream_setpoints
    assert st.pulse_us == pytest.approx(tuple(ServoMap.default().pulse_us(q1)), abs=0.5)


def test_cli_send_stream_status(board, tmp_path, capsys) -> None:
    from arm5_pin.cli import main

    assert main(["send", "--port", board.port, "45", "90", "0", "0", "90", "--deg", "--duration", "0", "--yes"]) == 0
    assert "sent 1000.0 1500.0 1500.0 1500.0 1500.0 us" in capsys.readouterr().out
    t = np.arange(0, 0.4, 0.02)
    q = np.tile(np.radians([45, 90, 0, 0, 90]), (len(t), 1))
    q[:, 2] += 0.2 * t
    csv = tmp_path / "traj.csv"
    np.savetxt(csv, np.column_stack([t, q]), delimiter=",", header="t,joint1,joint2,joint3,joint4,joint5", comments="")
    assert main(["stream", "--port", board.port, str(csv)]) == 0
    assert "streamed 20 of 20 setpoints" in capsys.readouterr().out
    assert main(["status", "--port", board.port, "--json"]) == 0
    import json

    st = json.loads(capsys.readouterr().out)
    assert st["state"] == "ACTIVE" and st["stream_gaps"] == 0
    # out-of-range input is refused before the port is touched
    assert main(["send", "--port", board.port, "190", "90", "0", "0", "90", "--deg"]) == 2
    assert "joint1" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("t,a,b\n0,1,2\n")
    assert main(["stream", "--port", board.port, str(bad)]) == 2
    assert "header" in capsys.readouterr().err


def test_cli_firmware_config_matches_committed_header(tmp_path, capsys) -> None:
    from arm5_pin.cli import main

    out = tmp_path / "arm5_config.h"
    assert main(["firmware-config", "-o", str(out)]) == 0
    assert out.read_text() == (ROOT / "firmware/arm5_servo/arm5_config.h").read_text()


def test_vcd_trace_records_the_pins(tmp_path) -> None:
    vcd = tmp_path / "pins.vcd"
    board = EmulatedBoard(vcd=vcd)
    board.start()
    try:
        with ServoBridge(board.port) as br:
            br.enable()
            br.move_to(np.radians([90, 90, 0, 0, 90]), 0.0)
            t = br.status().uptime
            _wait_pulses(board, t, count=3)
    finally:
        board.close()
    text = vcd.read_text()
    assert "D2_OC3B" in text and "D7_OC4B" in text
    assert text.count("\n#") > 10  # time stamps of pin changes


def test_watchdog_release_stops_the_pulses_on_a_board_built_for_it() -> None:
    """watchdog_action = "release" in the description: a firmware built for it stops the pulses."""
    from arm5_pin.hardware.protocol import stream_data

    text = (ROOT / "src/arm5_pin/data/arm5.toml").read_text()
    text = text.replace('watchdog_action = "hold"', 'watchdog_action = "release"')
    text = text.replace("watchdog_ms = 250", "watchdog_ms = 120")
    params = ArmParams.from_toml(text, source="release.toml")
    with ServoBridge("sim", params, timeout=1.0) as br:
        assert br.info.watchdog_action == "release" and br.info.watchdog == pytest.approx(0.12)
        q = np.radians([90, 90, 0, 0, 90])
        br.enable()
        br.move_to(q, 0.0)
        for k in range(10):  # one setpoint per 20 ms of the board's clock, then none
            br.request(Command.STREAM, stream_data(k + 1, 20, [int(x) for x in br.servo.ticks(q)]))
            _wait_board(br.board, PERIOD)
        st = last = br.status()
        while not st.watchdog_trips and st.uptime < last.uptime + 1.0:  # 8 watchdog times
            st = br.wait_board_time(0.01)
        assert st.watchdog_trips == 1 and not st.outputs_on and st.state == State.ARMED
        _wait_board(br.board, 0.3)
        tr = br.board.pulses()
        # The release switches the outputs off between two pulses (never a cut pulse), so at most
        # the pulse of the period in which the trip happened may start after it: none may start
        # a period or more after the status that reported the trip (board's microsecond clock).
        released_by = st.uptime_us * 1e-6 + PERIOD
        assert all(not (tr.on(p)[0] > released_by).any() for p in PINS), "pulses after the release"
        assert all((tr.on(p)[0] < released_by).any() for p in PINS)  # and there were pulses before
        br.move_to(np.radians([95, 90, 0, 0, 90]), 0.2)  # restarts from the last pose
        assert br.status().outputs_on


def test_switching_outputs_never_gives_a_short_or_long_pulse(bridge, board) -> None:
    """ENABLE/DISABLE at every phase of the PWM period: each pulse is whole (servos read a cut
    or late-started pulse as a position outside their range)."""
    q = np.radians([30.0, 150.0, 45.0, -60.0, 10.0])
    want = ServoMap.default().pulse_us(q)
    t0 = bridge.status().uptime
    for k in range(16):  # phases timed by the board's clock (a STATUS takes about 6 ms of it)
        bridge.enable()
        bridge.move_to(q, 0.0)
        bridge.wait_board_time(0.004 + 0.0037 * k)
        bridge.disable()
        if k % 4:
            bridge.wait_board_time(0.003 * (k % 4))
    bridge.wait_board_time(0.2)
    tr = board.pulses()
    for p, w in zip(PINS, want, strict=True):
        rise, width = tr.on(p)
        width = width[rise > t0]
        assert len(width) >= 5  # short enables may end before their first whole pulse
        # a cut or late-started pulse would be off by tens of us at least; the trace's edge
        # jitter is about 1 us
        assert np.abs(width - w).max() <= 2.0, f"pin {p}: {np.unique(np.round(width))} us, want {w:g}"


def test_the_bridge_reports_frames_made_stale_by_another_host(bridge) -> None:
    """Another host's HELLO moves the board's sequence window; the bridge's next command is then
    behind it and refused as STALE (nothing applied), with a hint; a new handshake recovers."""
    other = (bridge._seq + 128) & 0xFF
    assert _exchange(bridge, encode_frame(other, Command.HELLO, hello_data())).seq == other
    before = _raw_status(bridge, (other + 1) & 0xFF)
    with pytest.raises(NakError, match="STALE.*another host") as info:
        bridge.enable()
    assert info.value.code == ErrorCode.STALE
    bridge.close()
    bridge.connect()  # the handshake restarts the window at the bridge's seq
    st = bridge.status()
    assert st.state == before.state == State.DISABLED and st.stale_frames == before.stale_frames + 1
    bridge.enable()
    assert bridge.status().state == State.ARMED


def test_an_estop_written_by_another_process_is_obeyed_and_moves_no_window(bridge, board) -> None:
    """``ServoBridge.estop_line``: another process writes the ESTOP frame itself to a duplicate of
    the port, with the shared seq (64 behind the bridge's). The board obeys it in every case (a
    partial frame of the bridge's before it, the seq wrapping, a fresh sequence window), and its
    seq never moves the board's window: the bridge's frames after it are taken, none is stale."""
    import subprocess
    import sys

    from arm5_pin.hardware.bridge import ESTOP_LINE_BEHIND

    line = bridge.estop_line()
    writer = (  # another process: the frame with the seq in the shared byte, as the panel's does
        "import mmap, os, sys\n"
        "frames = [bytes.fromhex(h) for h in sys.stdin.read().split()]\n"
        "os.write({0}, frames[mmap.mmap({1}, 1)[0]])\n"
    )
    frames = " ".join(f.hex() for f in line.frames)
    pose = np.radians([90, 90, 0, 0, 90])
    for case in ("plain", "after a partial frame", "seq wrapping", "fresh window"):
        if case == "seq wrapping":  # the bridge's seq passes 255 -> 0 in between
            while bridge._seq < 250:
                bridge.status()
        if case == "fresh window":  # a new handshake restarts the board's window at the bridge's seq
            bridge.close()
            bridge.connect()
            line = bridge.estop_line()  # the line of the port as it is open now
        bridge.enable()
        bridge.move_to(pose, 0.0)
        st0 = bridge.status()
        assert st0.outputs_on
        assert line.seq[0] == (bridge._seq - ESTOP_LINE_BEHIND) & 0xFF
        if case == "after a partial frame":  # a MOVE of the bridge's cut short before the ESTOP
            bridge.send_raw(encode_frame((bridge._seq + 1) & 0xFF, Command.MOVE, move_data([3000] * 5, 0))[:7])
        fds = (line.fd, line.seq_fd)
        subprocess.run([sys.executable, "-c", writer.format(*fds)], input=frames, text=True, pass_fds=fds, check=True)
        st = bridge.status()  # its reply (another seq) is passed over as a stray one
        assert st.state == State.ESTOP and not st.outputs_on, case
        assert st.stale_frames == st0.stale_frames, case
        bridge.enable()  # seq-checked: refused as STALE had the ESTOP moved the window
        bridge.move_to(pose, 0.0)
        st = bridge.status()
        assert st.state == State.ACTIVE and st.stale_frames == st0.stale_frames, case
    bridge.disable()
