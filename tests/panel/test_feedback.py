"""What the panel shows of the servos, computed on the host: torque margins holding the commanded
pose (with the payload), the bus servos' feedback (measured angle, load, temperature, voltage),
a servo's fault stopping the motion with its joint named, and the twin's measured tracking error.

On the emulated Feetech bus (an SO-101 description with STS3215 bus servos, the bus's load from
the arm's gravity torque) and on the emulated Mega2560 board (hobby servos: no feedback). Every
wait is on the bus's or the board's state, or on the controller's; wall-clock timeouts only end
a hang.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
import pytest
from feetech_loopback import so101_toml

from arm5_pin import Arm, ArmParams
from arm5_pin.dynamics.check import check_pose
from arm5_pin.hands_on.twin import LOW_MARGIN, MarginMonitor, margin_flag
from arm5_pin.hardware.feetech.driver import FeetechDriver
from arm5_pin.hardware.feetech_sim import ErrorBit
from arm5_pin.hardware.feetech_sim import FeetechBus as EmulatedBus
from arm5_pin.panel import PanelController, view

#: The SO-101 with half a kilogram at the tool: its shoulder holds the neutral pose with little
#: to spare (margin 8 %) and stalls with the upper arm forward (SO101_OUT, margin -31 %).
PAYLOAD_KG = 0.5
SO101_OUT = np.array([0.0, 1.2, -1.2, 0.0, 0.0, 0.5])
SO101_UP = np.array([0.0, -1.2, 1.2, 0.0, 0.0, 0.5])
PATIENCE = 120.0  # s of wall clock: the safety net of every wait


def so101_params(payload_kg: float = PAYLOAD_KG) -> ArmParams:
    return ArmParams.from_toml(so101_toml(extra=f"\n[tool]\npayload_kg = {payload_kg}\n"))


def wait_for(cond, what: str, c: PanelController | None = None):
    end = time.monotonic() + PATIENCE
    while time.monotonic() < end:
        if c is not None:
            c.heartbeat()
        value = cond()
        if value:
            return value
        time.sleep(0.01)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture
def bus_rig():
    """The panel's controller on an emulated bus of six STS3215s (real-time bus clock)."""
    params = so101_params()
    bus = EmulatedBus(params)
    bus.start()
    driver = FeetechDriver(bus.port, params)
    driver.open()
    c = PanelController(driver, heartbeat_timeout=10.0, margin_interval=0.0)
    try:
        c.start()
        c.enable()
        yield bus, c
    finally:
        c.close()
        driver.close()
        bus.close()


def at(bus: EmulatedBus, q: np.ndarray, tol: float = 0.01) -> bool:
    """The bus's servos are at ``q`` (rad, by the bus's own shafts)."""
    return bool(np.all(np.abs(bus.joint_positions() - q) < tol))


def test_margin_flags() -> None:
    assert [margin_flag(m) for m in (1.0, LOW_MARGIN, LOW_MARGIN - 1e-6, 0.0, -1e-6, None)] == [
        "ok",
        "ok",
        "low",
        "low",
        "stall",
        None,
    ]


def test_margin_monitor_is_check_pose_throttled() -> None:
    arm = Arm(so101_params())
    now = [0.0]
    mon = MarginMonitor(arm, interval=0.5, clock=lambda: now[0])
    v = mon.update(arm.neutral())
    np.testing.assert_allclose(v["margins"], check_pose(arm, arm.neutral()).margins[0])
    assert v["worst_joint"] == "shoulder_lift" and v["flags"][1] == "low" and v["payload_kg"] == PAYLOAD_KG
    assert mon.update(SO101_OUT) is v and mon.computations == 1  # too soon: the last view
    now[0] = 0.6
    w = mon.update(SO101_OUT)
    assert (
        mon.computations == 2
        and w["flags"][1] == "stall"
        and w["worst"] == pytest.approx(check_pose(arm, SO101_OUT).margin)
    )
    now[0] = 5.0
    assert mon.update(SO101_OUT) is w and mon.computations == 2  # the same pose: not again
    with pytest.raises(Exception, match="servos"):
        MarginMonitor(Arm(ArmParams.default()))


def test_bus_panel_shows_feedback_margins_and_measured_twin(bus_rig) -> None:
    bus, c = bus_rig
    snap = c.snapshot()
    fb = snap["feedback"]
    assert set(fb) == {"measured", "load", "temperature", "voltage", "current"}
    assert snap["faults"] == [] and snap["twin"]["source"] == "measured"
    bus.set_temperature(47.0, servo_id=4)
    c.move_joints(SO101_UP)
    wait_for(lambda: c._motion is None and at(bus, SO101_UP), "the arm at the pose", c)
    st = c._poll_status()
    snap = c.snapshot()
    fb = snap["feedback"]
    np.testing.assert_allclose(fb["measured"], bus.joint_positions(), atol=2 * 2 * math.pi / 4096)
    assert fb["temperature"][3] == 47.0 and fb["temperature"][0] == pytest.approx(st.temperature[0])
    np.testing.assert_allclose(fb["voltage"], 7.4)
    # the bus's load is the arm's gravity torque over the servo's stall torque (its sign the joint's)
    tau = Arm(c.params).gravity_torque(bus.joint_positions())
    np.testing.assert_allclose(np.array(fb["load"])[:5], tau[:5] / 1.912, atol=0.01)
    m = snap["margin"]
    np.testing.assert_allclose(m["margins"], check_pose(Arm(c.params), c.q_cmd).margins[0])
    assert m["worst_joint"] == "elbow_flex" and all(f == "ok" for f in m["flags"])
    # the twin: commanded minus measured (the same state), small at rest on the commanded pose
    tw = snap["twin"]
    np.testing.assert_allclose(tw["error"], np.array(snap["q_cmd"]) - np.array(fb["measured"]), atol=1e-12)
    assert 0.0 < tw["max_error"] < 0.02


def test_a_pose_the_shoulder_cannot_hold_is_flagged_and_its_overload_stops_the_motion(bus_rig) -> None:
    bus, c = bus_rig
    m = c.snapshot()["margin"]
    assert m["worst_joint"] == "shoulder_lift" and m["flags"][1] == "low"  # holding the neutral pose: 8 %
    c.move_joints(SO101_OUT)  # the panel shows it, the servo finds out
    wait_for(lambda: c.stop is not None, "the motion to stop", c)
    snap = c.snapshot()
    assert snap["stop"]["kind"] == "fault"
    assert snap["stop"]["reason"].startswith("servo fault: shoulder_lift: overload")
    assert snap["faults"][0]["joint"] == "shoulder_lift" and snap["faults"][0]["kind"] == "overload"
    assert snap["motion"] is None and c._motion is None
    # the margin of the commanded pose went below zero on the way
    assert snap["margin"]["flags"][1] == "stall" and snap["margin"]["worst"] < 0
    # nothing moves any more: the bus's shafts hold where they stopped
    here = bus.joint_positions()
    t0 = bus.board_time()
    assert bus.wait_until(lambda: bus.board_time() > t0 + 0.3, timeout=PATIENCE)
    np.testing.assert_allclose(bus.joint_positions()[[0, 2, 3, 4, 5]], here[[0, 2, 3, 4, 5]], atol=0.01)
    with pytest.raises(Exception, match="enable"):
        c.move_joints(SO101_UP)  # the panel refuses to start until enabled again


def test_an_injected_overheat_stops_a_running_motion_and_names_the_joint(bus_rig) -> None:
    bus, c = bus_rig
    params = so101_params(0.0)
    assert params.joint_names == c.params.joint_names
    c.set_speed(0.05)
    target = np.array(c.q_cmd)
    target[0] = 1.5  # a slow sweep of the pan joint
    c.move_joints(target)
    wait_for(lambda: abs(bus.joint_positions()[0]) > 0.05, "the pan joint to move", c)
    bus.inject_error(5, int(ErrorBit.OVERHEAT))
    wait_for(lambda: c.stop is not None, "the motion to stop", c)
    assert c.stop["kind"] == "fault" and "wrist_roll: overheat" in c.stop["reason"]
    assert c._motion is None
    pan = bus.joint_positions()[0]
    t0 = bus.board_time()
    assert bus.wait_until(lambda: bus.board_time() > t0 + 0.3, timeout=PATIENCE)
    assert abs(bus.joint_positions()[0] - pan) < 0.02 and pan < 1.4  # stopped, far from its target
    with pytest.raises(Exception, match="wrist_roll"):
        c.enable()  # refused while the servo reports the fault
    assert c.snapshot()["faults"][0]["joint"] == "wrist_roll"
    bus.clear_errors()
    c.enable()  # the fault has gone: enabled again, no fault shown
    wait_for(lambda: c.snapshot()["faults"] == [], "the fault to clear", c)


def test_view_of_a_driver_without_feedback() -> None:
    from arm5_pin.hardware.driver import DriverCapabilities, DriverState, JointFault, JointState

    st = JointState(state=DriverState.HOLDING, time=0.0, q_command=np.zeros(2))
    assert view.feedback_view(st, DriverCapabilities()) is None
    caps = DriverCapabilities(position_feedback=True, temperature_feedback=True)
    assert view.feedback_view(st, caps) == {"measured": None, "temperature": None}
    f = JointFault(joint="j2", kind="voltage", detail="servo ID 2 reports voltage")
    assert view.fault_reason([f]) == "servo fault: j2: voltage (servo ID 2 reports voltage)"


@pytest.mark.slow
def test_arm5_panel_drives_a_bus_arm_and_sends_its_feedback(tmp_path) -> None:
    import json
    import os
    import subprocess
    import urllib.request

    from websockets.sync.client import connect

    arm_file = tmp_path / "so101.toml"
    arm_file.write_text(so101_toml(extra="\n[tool]\npayload_kg = 0.5\n"))
    bus = EmulatedBus(ArmParams.load(arm_file))
    bus.start()
    cmd = [sys.executable, "-m", "arm5_pin", "panel", "--arm", str(arm_file), "--port", bus.port]
    cmd += ["--timeout", str(PATIENCE)]  # it stops by itself; its start-up can take 20 s on a busy machine
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:"), proc.stderr.read()
        with urllib.request.urlopen(url, timeout=PATIENCE) as r:
            assert r.status == 200
        ws_url = url.replace("http://", "ws://").replace("/?", "/ws?")
        with connect(ws_url, origin=url.split("/?")[0], max_size=None) as ws:  # the meshes: large frames
            msg = json.loads(ws.recv(timeout=PATIENCE))
            assert msg["type"] == "hello" and [j["name"] for j in msg["joints"]][0] == "shoulder_pan"
            while msg.get("type") != "state":
                m = ws.recv(timeout=PATIENCE)
                msg = json.loads(m) if isinstance(m, str) else {}  # bytes: the 3-D scene
        assert set(msg["feedback"]) == {"measured", "load", "temperature", "voltage", "current"}
        assert msg["margin"]["worst_joint"] == "shoulder_lift" and msg["margin"]["flags"][1] == "low"
        assert msg["twin"] is None or msg["twin"]["source"] == "measured"
        assert bus.stats["SYNC_READ"] > 0  # the panel read the bus's servos
    finally:
        proc.kill()
        proc.wait()
        bus.close()
