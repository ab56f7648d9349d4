"""The live twin and the emulated board's servo model: realistic lag, dead band, speed limit."""

from __future__ import annotations

import time

import numpy as np
import pytest

from arm5_pin.hands_on import JogSession, ScriptedKeys, parse_key_script, start_pose
from arm5_pin.hands_on.twin import LiveTwin, TwinError
from arm5_pin.hardware.ports import open_bridge
from arm5_pin.hardware.protocol import Command, move_data
from arm5_pin.hardware.servo_model import ServoModel
from arm5_pin.motion.jog import JogController

START = np.radians([90.0, 60.0, -30.0, 45.0, 90.0])


def test_servo_model_parameters(tmp_path, arm):
    m = ServoModel()
    assert m.speed_us_s(2000 / np.pi) == pytest.approx(2000 / 180 * 60 / 0.15)
    args = m.sim_args(arm.params)
    assert args[0] == "--servo" and args[1].startswith("2:2:") and len(args) == 2 * arm.nq
    f = tmp_path / "servo.toml"
    f.write_text("[servo_model]\ndeadband_us = 4\nseconds_per_60deg = 0.2\ntau_ms = 50\n")
    assert ServoModel.from_toml(f) == ServoModel(4.0, 0.2, 0.05)
    f.write_text("[servo_model]\nspeed = 4\n")
    with pytest.raises(TwinError, match="servo_model.speed"):
        ServoModel.from_toml(f)
    with pytest.raises(TwinError, match="seconds_per_60deg"):
        ServoModel(seconds_per_60deg=0)


def _until_settled(twin, min_sim_seconds=0.5, timeout=10.0):
    """Sample until the servo model has not moved for 0.2 s of simulated time (and at least
    ``min_sim_seconds`` of it passed); fail after ``timeout`` s of simulated time (the wall-clock
    bound only catches an emulator that stopped)."""
    out = []
    t_sim0 = None
    clock = twin.driver.board.board_time
    end = clock() + timeout
    wall_end = time.monotonic() + 600.0
    while clock() < end and time.monotonic() < wall_end:
        out.append(twin.sample())
        t = np.nanmax(twin.trace.time)
        t_sim0 = t if t_sim0 is None else t_sim0
        still = True
        for j in range(len(twin.trace.pins)):
            ts, sh = twin.trace.series(j)
            recent = sh[ts > t - 0.2]
            still = still and recent.size > 3 and np.ptp(recent) < 0.01
        if t - t_sim0 > min_sim_seconds and still:
            return out
        time.sleep(0.02)
    raise AssertionError("the servo model did not settle")


def _move(br, q, duration):
    br.request(Command.MOVE, move_data([int(t) for t in br.servo.ticks(q)], round(duration * 1000)))


@pytest.mark.firmware
def test_servo_model_lags_with_speed_limit_and_dead_band(arm):
    model = ServoModel(deadband_us=3.0, seconds_per_60deg=0.3, tau=0.03)
    br = open_bridge("sim", servo_model=model)
    try:
        twin = LiveTwin(br, use_status=True)
        start_pose(br, START)
        br.wait_board_time(0.3)
        target = START.copy()
        target[0] -= np.radians(90.0)  # 1000 us on joint1
        _move(br, target, 0.0)  # the firmware ramps at the joint's limit (6 rad/s = 3820 us/s)
        twin.command(target)
        # sample until the shaft has settled by the board's clock (the emulator may run slower
        # than real time on a loaded machine, so wall-clock waits prove nothing)
        samples = _until_settled(twin)
        t, shaft = twin.trace.series(0)
        rate = np.abs(np.diff(shaft) / np.diff(t))
        limit = model.speed_us_s(br.servo.slope[0])
        assert rate.max() <= limit * 1.01 and rate.max() > 0.9 * limit  # the servo's speed, not the board's
        # during the motion the twin saw a tracking error; afterwards it settled
        errs = [s.max_error_deg for s in samples]
        assert max(errs) > 30 and errs[-1] < 0.15  # the pin trace reads pulses about 0.6 us long
        assert samples[-1].reported is not None and np.allclose(samples[-1].reported, target, atol=1e-3)
        # a change inside the dead band does not move the shaft
        before = twin.trace.poll()[0]
        small = target.copy()
        small[0] += 2.0 / br.servo.slope[0]  # +2 us
        _move(br, small, 0.0)
        _until_settled(twin, min_sim_seconds=0.3)
        assert twin.trace.poll()[0] == pytest.approx(before, abs=0.01)
    finally:
        br.close()


@pytest.mark.firmware
def test_twin_during_jog_at_20_hz_or_more(arm):
    br = open_bridge("sim")
    try:
        q0 = start_pose(br, START)
        # the emulated board's servo model is read from its log (no serial traffic), so the twin
        # keeps up with the loop even when the emulator runs slower than real time
        twin = LiveTwin(br, rate_hz=25.0, use_status=False)
        c = JogController(arm, q0, linear_speed=0.04)
        JogSession(br, c, ScriptedKeys(parse_key_script("0 a down\n0.8 a up\n")), twin=twin, tail=0.5).run()
        s = twin.samples
        assert twin.rate() >= 20.0
        moving = [x for x in s if x.t < 0.8 and x.error is not None]
        assert moving and max(x.max_error_deg for x in moving) > 0.1  # the servo lags the command
        _until_settled(twin, min_sim_seconds=0.0)
        twin.use_status = True
        last = twin.sample()
        # the servos catch up with what the board holds; the deadman's STOP halts the board
        # where its ramp was: within about one period of motion of the last setpoint on a real
        # board, a few when the emulator runs slower than the host (a loaded machine)
        assert np.degrees(np.max(np.abs(last.servo - last.reported))) < 0.15
        assert last.max_error_deg < 5.0
    finally:
        br.close()


@pytest.mark.slow
@pytest.mark.firmware
def test_twin_shows_actual_and_ghost_in_the_viewer(arm):
    from arm5_pin.viz import ArmViewer

    br = open_bridge("sim")
    try:
        start_pose(br, START)
        with ArmViewer(arm) as viewer:
            twin = LiveTwin(br, viewer)
            target = START + np.radians([10.0, 0, 0, 0, 0])
            _move(br, target, 0.5)
            twin.command(target)
            s0 = twin.sample()
            assert np.allclose(viewer.q_planned, target)
            s1 = _until_settled(twin)[-1]
            assert np.allclose(viewer.q, s1.servo, atol=1e-9)
            assert s0.max_error_deg > s1.max_error_deg and s1.max_error_deg < 0.15
    finally:
        br.close()


def test_twin_rate_is_checked():
    class FakeBridge:  # only the attributes the twin reads; no board traffic in this test
        from arm5_pin.description.params import ArmParams

        params = ArmParams.default()

    with pytest.raises(TwinError, match="at least 20 Hz"):
        LiveTwin(FakeBridge(), rate_hz=10)


class SlowViewer:
    """A viewer that takes 0.25 s to draw a pose (meshcat on a loaded machine with software
    rendering took about that): the twin must not pass that on to the stream."""

    def __init__(self) -> None:
        self.shown = 0

    def show(self, q) -> None:
        time.sleep(0.25)
        self.shown += 1

    def show_planned(self, q) -> None:
        pass


@pytest.mark.firmware
@pytest.mark.parametrize("use_status", [False, True], ids=["servo-model", "status"])
def test_the_twin_does_not_slow_the_stream(use_status):
    """24 Hz stays 24 Hz by the board's clock with the twin sampling (its own thread, sharing the
    bridge for STATUS on a real board) and a slow viewer drawing (another thread, newest first)."""
    br = open_bridge("sim")
    try:
        start_pose(br, START)
        viewer = SlowViewer()
        twin = LiveTwin(br, viewer, rate_hz=25.0, use_status=use_status)
        t = np.arange(72) / 24.0  # 3 s at 24 Hz
        q = START + np.outer(0.3 * np.sin(np.pi * t / 3.0), [1, 0, 0, 0, 0])
        before = br.status()
        twin.start()
        try:
            report = br.stream((t, q), 24.0, progress=lambda k, n: twin.command(q[k - 1]))
        finally:
            twin.stop()
        after = br.status()
        # the board's own count and clock: every setpoint, at 24 Hz of board time
        assert after.stream_setpoints - before.stream_setpoints == 72 and after.stream_gaps == 0
        assert report.clock == "board" and report.rate_hz == pytest.approx(24.0, rel=0.03)
        board_s = (after.uptime_us - before.uptime_us) / 1e6
        assert 71 / 24.0 <= board_s <= 71 / 24.0 + 1.0
        # the twin sampled at its rate by the same clock; the viewer drew what it could
        assert twin.rate() >= 20.0 and len(twin.samples) >= 60
        assert 1 <= viewer.shown <= len(twin.samples) + 1 and twin.drawn == viewer.shown  # + the last, on stop
        if use_status:
            assert all(s.reported is not None for s in twin.samples[5:])
    finally:
        br.close()


@pytest.mark.slow
@pytest.mark.firmware
def test_cli_jog_with_the_twin(tmp_path, capsys):
    from arm5_pin.cli import main

    keys = tmp_path / "keys.txt"
    keys.write_text("0 w down\n0.3 w up\n")
    assert main(["jog", "--port", "sim", "--keys", str(keys), "--start", "90", "60", "-30", "45", "90", "--twin"]) == 0
    err = capsys.readouterr().err
    assert "live twin: http://127.0.0.1:" in err and "the emulated servos" in err


@pytest.mark.slow
@pytest.mark.firmware
def test_cli_stream_with_the_twin(tmp_path, capsys):
    import re

    from arm5_pin.cli import main

    t = np.arange(48) / 24.0
    q = np.radians([90.0, 60.0, -30.0, 45.0, 90.0]) + np.outer(0.3 * np.sin(np.pi * t), [1, 0, 0, 0, 0])
    csv = tmp_path / "wave.csv"
    csv.write_text(
        "t,joint1,joint2,joint3,joint4,joint5\n"
        + "".join(",".join(f"{v:.6f}" for v in (a, *b)) + "\n" for a, b in zip(t, q, strict=True))
    )
    assert main(["stream", "--port", "sim", str(csv), "--twin"]) == 0
    cap = capsys.readouterr()
    assert "live twin: http://127.0.0.1:" in cap.err and "the emulated servos" in cap.err
    m = re.search(
        r"twin: (\d+) samples at ([\d.]+) Hz \(the board's clock\), (\d+) drawn, largest tracking error ([\d.]+) deg",
        cap.out,
    )
    assert m, cap.out
    # the twin samples at 25 Hz of the board's clock in its own thread, and the servo model lags
    assert int(m.group(1)) >= 40 and float(m.group(2)) >= 20.0 and int(m.group(3)) >= 1 and float(m.group(4)) > 0.0
    # the stream keeps its 24 Hz by the board's clock (the twin drew in meshcat meanwhile)
    s = re.search(r"streamed 48 of 48 setpoints at ([\d.]+) Hz by the board's clock", cap.out)
    assert s and float(s.group(1)) == pytest.approx(24.0, rel=0.03), cap.out
