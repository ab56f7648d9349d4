"""FeetechDriver on a loopback bus of six servos: the checks on open, torque on without a jump,
goals in one SYNC_WRITE, feedback in SI units, faults, E-STOP and the host's watchdog."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from feetech_loopback import LoopbackBus, LoopServo, so101_servos, so101_toml

from arm5_pin.description import ArmParams
from arm5_pin.hardware.driver import DriverState, ServoDriver
from arm5_pin.hardware.feetech import driver as D
from arm5_pin.hardware.feetech.protocol import STS3215, ErrorBit, Instruction
from arm5_pin.hardware.servo import ServoRangeError


def wait_for(cond, timeout: float = 10.0) -> None:
    end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.01)


def test_it_is_a_servo_driver_with_feedback(loop_bus, so101_params) -> None:
    with D.FeetechDriver(loop_bus.port, so101_params) as arm:
        assert isinstance(arm, ServoDriver)
        caps = arm.capabilities
        assert caps.position_feedback and caps.load_feedback and caps.temperature_feedback
        assert caps.voltage_feedback and caps.current_feedback and caps.remembers_pose
        assert [i.id for i in arm.info] == [1, 2, 3, 4, 5, 6]
        assert all(i.model_number == 777 for i in arm.info)
        st = arm.joint_state()
        assert st.state == DriverState.DISABLED and st.q_command is None
        np.testing.assert_allclose(st.q_measured, 0.0, atol=1e-12)
        np.testing.assert_allclose(st.voltage, 7.4)
        np.testing.assert_allclose(st.temperature, 31.0)


def test_enable_holds_the_measured_position(loop_bus, so101_params) -> None:
    loop_bus.servos[1].raw = 2048 + 300  # shoulder_lift was left elsewhere
    with D.FeetechDriver(loop_bus.port, so101_params) as arm:
        arm.enable()
        st = arm.joint_state()
        assert st.state == DriverState.HOLDING
        assert loop_bus.servos[1].get("goal_position") == 2348
        assert loop_bus.servos[1].get("torque_enable") == 1
        np.testing.assert_allclose(st.q_measured[1], 300 * 2 * math.pi / 4096, atol=1e-12)
        time.sleep(0.1)
        assert abs(loop_bus.servos[1].raw - 2348) < 1e-9  # nothing jumped


def test_goals_go_in_one_sync_write_and_the_servos_get_there(loop_bus, so101_params) -> None:
    with D.FeetechDriver(loop_bus.port, so101_params) as arm:
        arm.enable()
        q = np.array([0.3, -0.5, 0.7, -0.2, 1.0, 0.4])
        arm.joint_state()  # answered: the bus has read every packet before
        n = len(loop_bus.received)
        arm.move_to(q, 0.5)
        arm.joint_state()
        sent = loop_bus.received[n:]
        writes = [p for p in sent if p.instruction == Instruction.SYNC_WRITE]
        assert len(writes) == 1 and writes[0].params[:2] == bytes([STS3215["goal_position"].address, 6])
        st = arm.wait_settled(timeout=20)
        np.testing.assert_allclose(st.q_measured, q, atol=2 * 2 * math.pi / 4096)
        ticks = [s.get("goal_position") for s in loop_bus.servos]
        assert ticks == [round(2048 + v * 4096 / (2 * math.pi)) for v in q]


def test_positions_outside_the_calibrated_range_send_nothing(loop_bus, so101_params) -> None:
    with D.FeetechDriver(loop_bus.port, so101_params) as arm:
        arm.enable()
        arm.joint_state()
        n = len(loop_bus.received)
        bad = np.zeros(6)
        bad[5] = 1.9  # the gripper opens to 1.745 rad
        with pytest.raises(ServoRangeError, match=r"q: gripper: 1\.9 rad .* outside the calibrated range .*ID 6"):
            arm.move_to(bad)
        with pytest.raises(ServoRangeError, match="elbow_flex: nan is not a finite number"):
            arm.send_setpoint([0, 0, math.nan, 0, 0, 0], 0.02)
        with pytest.raises(ServoRangeError, match=r"expected shape \(\.\.\., 6\)"):
            arm.move_to([0.0] * 5)
        arm.joint_state()
        assert [p.instruction for p in loop_bus.received[n:]] == [Instruction.SYNC_READ]


def test_a_missing_servo_is_named_and_nothing_is_written() -> None:
    servos = so101_servos(6)
    servos[3].quiet = True
    with LoopbackBus(servos) as bus:
        with pytest.raises(D.ServoMissingError, match=r"wrist_flex \(ID 4\): no servo answers ID 4") as e:
            D.FeetechDriver(bus.port, ArmParams.from_toml(so101_toml()))
        assert e.value.joint == "wrist_flex" and e.value.servo_id == 4 and e.value.field == "id"
        assert not [p for p in bus.received if p.instruction in (Instruction.WRITE, Instruction.SYNC_WRITE)]


def test_a_duplicated_id_is_named() -> None:
    servos = [*so101_servos(6), LoopServo(3)]
    with LoopbackBus(servos) as bus:
        with pytest.raises(D.DuplicateIdError, match=r"elbow_flex \(ID 3\): more than one servo answers ID 3"):
            D.FeetechDriver(bus.port, ArmParams.from_toml(so101_toml()))


def test_a_wrong_model_is_named() -> None:
    servos = so101_servos(6)
    servos[0] = LoopServo(1, model=1284)
    with LoopbackBus(servos) as bus:
        with pytest.raises(D.WrongModelError, match=r"shoulder_pan \(ID 1\): the servo reports model number 1284"):
            D.FeetechDriver(bus.port, ArmParams.from_toml(so101_toml()))


def test_a_12v_supply_on_7v4_servos_keeps_torque_off() -> None:
    with LoopbackBus(so101_servos(6, voltage_v=12.1)) as bus:
        with D.FeetechDriver(bus.port, ArmParams.from_toml(so101_toml())) as arm:
            with pytest.raises(
                D.SupplyVoltageError,
                match=r"shoulder_pan \(ID 1\): the supply measures 12\.1 V, outside "
                r"the STS3215's 6\.\.8\.4 V \(a STS3215-12V servo",
            ):
                arm.enable()
            assert not any(s.get("torque_enable") for s in bus.servos)
        with D.FeetechDriver(bus.port, ArmParams.from_toml(so101_toml(model="STS3215-12V"))) as arm:
            arm.enable()
            arm.joint_state()
            assert all(s.get("torque_enable") for s in bus.servos)


def test_a_servo_error_stops_the_motion_and_names_the_joint(loop_bus, so101_params) -> None:
    with D.FeetechDriver(loop_bus.port, so101_params) as arm:
        arm.enable()
        arm.send_setpoint(np.zeros(6), 0.02)
        loop_bus.servos[2].error = int(ErrorBit.OVERLOAD)
        with pytest.raises(D.ServoFaultError, match=r"elbow_flex \(ID 3\): overload") as e:
            arm.send_setpoint(np.full(6, 0.01), 0.02)
        assert e.value.joint == "elbow_flex" and e.value.faults[0].kind == "overload"
        st = arm.joint_state()
        assert st.state == DriverState.FAULT and st.faults[0].joint == "elbow_flex"
        with pytest.raises(D.DriverStateError, match="a servo reported a fault"):
            arm.move_to(np.zeros(6))
        loop_bus.servos[2].error = 0
        arm.enable()
        arm.move_to(np.zeros(6), 0.1)


def test_estop_turns_torque_off_and_enable_rearms(loop_bus, so101_params) -> None:
    with D.FeetechDriver(loop_bus.port, so101_params) as arm:
        arm.enable()
        arm.joint_state()
        n = len(loop_bus.received)
        arm.estop()
        assert not any(s.get("torque_enable") for s in loop_bus.servos)
        first = loop_bus.received[n]  # one SYNC_WRITE turns every servo's torque off
        assert first.instruction == Instruction.SYNC_WRITE and first.params[:2] == bytes([40, 1])
        assert list(first.params[2::2]) == [1, 2, 3, 4, 5, 6] and not any(first.params[3::2])
        assert arm.joint_state().state == DriverState.ESTOP
        with pytest.raises(D.DriverStateError, match="emergency-stopped"):
            arm.send_setpoint(np.zeros(6), 0.02)
        arm.enable()
        arm.joint_state()
        assert all(s.get("torque_enable") for s in loop_bus.servos)


@pytest.mark.parametrize("action", ["hold", "release"])
def test_the_host_watchdog_holds_or_releases(loop_bus, action: str) -> None:
    params = ArmParams.from_toml(so101_toml(extra=f'\n[controller]\nwatchdog_ms = 100\nwatchdog_action = "{action}"\n'))
    with D.FeetechDriver(loop_bus.port, params) as arm:
        arm.enable()
        q = np.zeros(6)
        for k in range(5):
            q[0] = 0.02 * k
            arm.send_setpoint(q, 0.02)
        wait_for(lambda: arm.watchdog_trips == 1)
        st = arm.wait_settled()
        if action == "hold":  # the last setpoint held: the servos get there
            assert st.state == DriverState.HOLDING and all(s.get("torque_enable") for s in loop_bus.servos)
            assert loop_bus.servos[0].get("goal_position") == round(2048 + 0.08 * 4096 / (2 * math.pi))
            np.testing.assert_allclose(st.q_measured[0], 0.08, atol=1.5 * 2 * math.pi / 4096)
        else:
            assert st.state == DriverState.DISABLED and not any(s.get("torque_enable") for s in loop_bus.servos)


def test_a_repeated_last_setpoint_is_reached(loop_bus, so101_params) -> None:
    with D.FeetechDriver(loop_bus.port, so101_params) as arm:
        arm.enable()
        q = np.zeros(6)
        for k in range(1, 11):  # faster than the loopback servo follows, then the last one again
            q[0] = 0.05 * k
            arm.send_setpoint(q, 0.01)
        for _ in range(3):
            arm.send_setpoint(q, 0.01)
        assert min(s.get("goal_speed") for s in loop_bus.servos[:1]) > 1
        arm.stop(halt=False)
        np.testing.assert_allclose(arm.wait_settled(timeout=10).q_measured[0], 0.5, atol=1.5 * 2 * math.pi / 4096)


def test_stream_reports_like_the_bridge(loop_bus, so101_params) -> None:
    with D.FeetechDriver(loop_bus.port, so101_params) as arm:
        arm.enable()
        arm.send_setpoint(np.zeros(6), 0.02)  # a live stream before: its watchdog must not stop this one
        time.sleep(0.3)
        t = np.arange(0, 0.5, 0.02)
        q = np.zeros((len(t), 6))
        q[:, 0] = 0.4 * t
        rep = arm.stream((t, q), 50.0)
        assert rep.setpoints == len(t) and rep.clock == "host" and rep.rate_hz == pytest.approx(50, rel=0.2)
        assert loop_bus.servos[0].get("goal_position") == round(2048 + q[-1, 0] * 4096 / (2 * math.pi))
        assert arm.wait_settled().state == DriverState.HOLDING
        with pytest.raises(D.FeetechInputError, match="shoulder_pan: needs"):
            arm.stream((t, np.where(t[:, None] > 0.2, 1.0, q)), 50.0)  # a 1 rad step in 20 ms
        with pytest.raises(D.FeetechInputError, match="rate_hz: 900 Hz is above what the bus carries"):
            arm.stream((t, q), 900.0)


def test_a_checksum_error_is_retried(loop_bus, so101_params) -> None:
    with D.FeetechDriver(loop_bus.port, so101_params) as arm:
        loop_bus.servos[4].corrupt = 1
        st = arm.joint_state()
        assert st.q_measured is not None and arm.bus.counters.retries >= 1 and arm.bus.counters.damaged >= 1
        # the bus's own report, for displays
        assert st.detail["retries"] >= 1 and st.detail["damaged_packets"] >= 1
        assert st.detail["ids"] == [1, 2, 3, 4, 5, 6] and st.detail["ticks"] == [2048] * 6
        assert st.detail["state"] == "DISABLED" and st.detail["torque_on"] == [False] * 6


def test_an_uncalibrated_description_is_refused() -> None:
    with pytest.raises(ValueError, match=r"servos\.shoulder_pan: not calibrated.*arm5 bus calibrate"):
        D.FeetechDriver("/dev/null", ArmParams.from_toml(so101_toml(calibrated=False)), open=False)
