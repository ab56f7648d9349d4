"""``arm5 jog / teach / run / panel`` and the live twin on a bus arm (an SO-101 on the emulated
STS3215 bus): the same commands as on the Mega2560 board, through the driver the description
chooses; the twin's actual arm is the measured one."""

from __future__ import annotations

import subprocess
import sys
import tomllib
import urllib.request

import numpy as np
import pytest
from feetech_loopback import so101_toml

from arm5_pin import Arm
from arm5_pin.cli import main
from arm5_pin.description import ArmParams
from arm5_pin.hands_on.twin import LiveTwin
from arm5_pin.hardware.drivers import open_driver
from arm5_pin.hardware.feetech.driver import FeetechDriver
from arm5_pin.hardware.feetech_sim import FeetechBus as EmulatedBus

START = ["0", "20", "-20", "20", "0", "10"]


@pytest.fixture
def so101(tmp_path):
    path = tmp_path / "so101.toml"
    path.write_text(so101_toml())
    return path


@pytest.fixture
def sim(so101):
    bus = EmulatedBus(ArmParams.load(so101), initial=np.radians([float(v) for v in START]))
    bus.start()
    yield bus
    bus.close()


def test_open_driver_chooses_the_driver_from_the_description(so101) -> None:
    with open_driver(ArmParams.load(so101), "sim") as d:
        assert isinstance(d, FeetechDriver) and d.capabilities.load_feedback and d.sim is not None
    with pytest.raises(ValueError, match="--port: give the bus's serial port"):
        open_driver(ArmParams.load(so101), None)


def test_jog_moves_the_tool_on_the_bus_arm(so101, sim, tmp_path, capsys) -> None:
    keys = tmp_path / "keys.txt"
    keys.write_text("0 a down\n0.5 a up\n")  # +y of the base for 0.5 s at 30 mm/s
    arm = Arm(ArmParams.load(so101))
    y0 = arm.fk(sim.joint_positions())[1, 3]
    assert main(["jog", "--arm", str(so101), "--port", sim.port, "--keys", str(keys), "--start", *START]) == 0
    assert "jogging at 50 Hz" in capsys.readouterr().err
    assert sim.wait_until(lambda: abs(arm.fk(sim.joint_positions())[1, 3] - y0 - 0.015) < 0.003, timeout=5.0)


def test_teach_then_run_on_the_bus_arm(so101, sim, tmp_path, capsys) -> None:
    keys = tmp_path / "teach.txt"
    keys.write_text("0 p down\n0 p up\n0.05 a down\n0.4 a up\n0.5 p down\n0.5 p up\n")
    prog = tmp_path / "prog.toml"
    argv = ["teach", "--arm", str(so101), "--port", sim.port, "--keys", str(keys), "--start", *START, "-o", str(prog)]
    assert main(argv) == 0
    assert f"wrote {prog}: 2 steps" in capsys.readouterr().out
    first = np.array(tomllib.loads(prog.read_text())["waypoints"][0]["q_deg"])
    argv = ["run", str(prog), "--arm", str(so101), "--port", sim.port, "--start", *START, "--yes"]
    assert main(argv) == 0
    assert "setpoints in" in capsys.readouterr().out.splitlines()[-1]
    last = np.array(tomllib.loads(prog.read_text())["waypoints"][-1]["q_deg"])
    assert np.abs(first - last).max() > 1.0  # the program moved the arm
    assert sim.wait_until(lambda: np.abs(np.degrees(sim.joint_positions()) - last).max() < 0.3, timeout=5.0)


def test_the_live_twin_shows_the_measured_arm(so101, sim) -> None:
    params = ArmParams.load(so101)
    with FeetechDriver(sim.port, params) as arm:
        twin = LiveTwin(arm)
        arm.enable()
        t = np.arange(0.0, 1.0, 0.02)
        q = np.tile(np.radians([float(v) for v in START]), (len(t), 1))
        q[:, 0] = 0.8 * t  # 0.8 rad/s: the shaft lags the setpoints
        twin.start()

        def progress(k: int, total: int) -> None:
            twin.command(q[k - 1])

        arm.stream((t, q), 50.0, progress=progress)
        twin.stop()
    moving = [s for s in twin.samples if s.error is not None and s.commanded is not None]
    assert len(moving) >= 10
    errors = np.array([s.error[0] for s in moving])
    assert np.median(errors) > 0.005  # commanded ahead of the measured shaft: a real tracking error
    for s in moving:
        assert s.servo is not None  # the measured angles, not the commanded ones


def test_the_panel_drives_a_bus_arm(so101, sim) -> None:
    proc = subprocess.Popen(
        # it stops by itself after 120 s; its start-up alone can take 20 s on a busy machine
        [sys.executable, "-m", "arm5_pin", "panel", "--arm", str(so101), "--port", sim.port, "--timeout", "120"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:"), proc.stderr.read()
        with urllib.request.urlopen(url, timeout=60) as r:
            assert r.status == 200
    finally:
        proc.terminate()
        proc.wait(timeout=20)
    assert sim.stats["SYNC_READ"] > 0  # the panel read the servos' feedback


def test_the_panel_controller_moves_the_bus_arm(so101) -> None:
    from arm5_pin.panel import PanelController

    params = ArmParams.load(so101)
    with FeetechDriver("sim", params) as d:
        c = PanelController(d, Arm(params))
        c.start()
        try:
            c.enable()
            target = np.radians([10.0, 20.0, -20.0, 10.0, 0.0, 5.0])
            c.move_joints(target)
            assert d.sim.wait_until(lambda: np.abs(d.sim.joint_positions() - target).max() < 0.003, timeout=20.0)
            # the page's reading of the arm is the servos' measured one (polled by the panel)
            assert d.sim.wait_until(lambda: np.abs(np.array(c.snapshot()["q_board"]) - target).max() < 0.003, 10.0)
            c.estop_now()
            assert d.sim.wait_until(lambda: not any(s.get("torque_enable") for s in d.sim.servos), timeout=5.0)
        finally:
            c.close()
