"""``arm5 status / send / stream`` on a bus arm (an SO-101 on the emulated STS3215 bus)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import threading

import numpy as np
import pytest
from feetech_loopback import so101_toml

from arm5_pin.cli import main
from arm5_pin.description import ArmParams
from arm5_pin.hardware.feetech_sim import ErrorBit
from arm5_pin.hardware.feetech_sim import FeetechBus as EmulatedBus


@pytest.fixture
def so101(tmp_path):
    path = tmp_path / "so101.toml"
    path.write_text(so101_toml())
    return path


@pytest.fixture
def sim(so101):
    bus = EmulatedBus(ArmParams.load(so101))
    bus.start()
    yield bus
    bus.close()


def write_csv(path, t, q, names) -> None:
    rows = ["t," + ",".join(names)] + [",".join(f"{v:.9g}" for v in (tk, *qk)) for tk, qk in zip(t, q, strict=True)]
    path.write_text("\n".join(rows) + "\n")


def _writes(bus) -> int:
    return sum(bus.stats[k] for k in ("WRITE", "SYNC_WRITE", "REG_WRITE", "ACTION"))


def test_status_reports_feedback_per_joint(so101, capsys) -> None:
    assert main(["status", "--arm", str(so101), "--port", "sim", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["state"] == "disabled" and [j["id"] for j in out["joints"]] == [1, 2, 3, 4, 5, 6]
    assert all(j["voltage_v"] == pytest.approx(7.4) and j["faults"] == [] for j in out["joints"])
    assert main(["status", "--arm", str(so101), "--port", "sim"]) == 0
    text = capsys.readouterr().out
    assert "state disabled" in text and "shoulder_pan" in text and "load %" in text


def test_send_moves_the_servos_from_where_they_are(so101, sim, capsys) -> None:
    q_deg = [10.0, -20.0, 30.0, 5.0, -40.0, 15.0]
    assert main(["send", "--arm", str(so101), "--port", sim.port, "--deg", *map(str, q_deg), "--duration", "0.5"]) == 0
    captured = capsys.readouterr()
    assert "moving from the measured pose 0.0 0.0" in captured.err
    assert captured.out.startswith("measured 10.0 -20.0 30.0")
    np.testing.assert_allclose(np.degrees(sim.joint_positions()), q_deg, atol=0.2)


def test_send_outside_the_calibrated_range_moves_nothing(so101, sim, capsys) -> None:
    writes = _writes(sim)
    assert main(["send", "--arm", str(so101), "--port", sim.port, "--deg", "0", "0", "0", "0", "0", "120"]) == 2
    assert "gripper: 2.0944 rad (120 deg) is outside the calibrated range" in capsys.readouterr().err
    assert _writes(sim) == writes


def test_stream_reports_the_measured_tracking_error(so101, sim, tmp_path, capsys) -> None:
    t = np.arange(0.0, 1.0, 0.01)
    q = np.zeros((len(t), 6))
    q[:, 0] = 0.3 * np.sin(np.pi * t)
    csv = tmp_path / "wave.csv"
    write_csv(csv, t, q, ArmParams.load(so101).joint_names)
    assert main(["stream", str(csv), "--arm", str(so101), "--port", sim.port]) == 0
    out = capsys.readouterr().out
    assert "streamed 100 of 100 setpoints" in out and "largest measured tracking error" in out
    err = float(out.split("largest measured tracking error ")[1].split(" deg")[0])
    assert 0.0 < err < 10.0
    assert math.degrees(sim.joint_positions()[0]) == pytest.approx(math.degrees(q[-1, 0]), abs=0.3)


def test_a_servo_fault_stops_the_stream_and_names_the_joint(so101, sim, tmp_path, capsys) -> None:
    t = np.arange(0.0, 2.0, 0.02)
    q = np.zeros((len(t), 6))
    q[:, 2] = 0.2 * t
    csv = tmp_path / "slow.csv"
    write_csv(csv, t, q, ArmParams.load(so101).joint_names)
    timer = threading.Timer(0.8, lambda: sim.inject_error(3, int(ErrorBit.OVERLOAD)))
    timer.start()
    try:
        code = main(["stream", str(csv), "--arm", str(so101), "--port", sim.port])
    finally:
        timer.cancel()
    assert code == 2
    assert "elbow_flex (ID 3): overload" in capsys.readouterr().err


@pytest.mark.slow
def test_stream_with_the_live_twin_on_a_bus_arm(so101, tmp_path, capsys) -> None:
    t = np.arange(0.0, 1.0, 0.02)
    q = np.zeros((len(t), 6))
    q[:, 0] = 0.6 * t
    csv = tmp_path / "ramp.csv"
    write_csv(csv, t, q, ArmParams.load(so101).joint_names)
    # the bus in a process of its own, as a real one is: the viewer's threads do not hold it up
    bus = subprocess.Popen(
        [sys.executable, "-m", "arm5_pin", "sim", "--bus", "feetech", "--arm", str(so101), "--seconds", "120"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        port = bus.stdout.readline().strip()
        assert main(["stream", str(csv), "--arm", str(so101), "--port", port, "--twin"]) == 0
    finally:
        bus.terminate()
        bus.wait(timeout=30)
    captured = capsys.readouterr()
    assert "(solid: the servos' measured positions; ghost: commanded)" in captured.err
    twin = captured.out.split("twin: ")[1]
    assert "(measured)" in twin and float(twin.split("largest tracking error ")[1].split(" deg")[0]) > 0.1
