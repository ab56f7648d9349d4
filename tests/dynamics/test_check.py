"""Torque checks along trajectories and at poses, and the planners and the IK that use them."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from arm5_pin import Arm, ArmParams
from arm5_pin.dynamics.check import TorqueLimitError, check_pose, check_torque
from arm5_pin.ik import solve_ik
from arm5_pin.ik.result import IKStatus
from arm5_pin.motion.cartesian import plan_cartesian
from arm5_pin.trajectory import plan_move, plan_via

_spec = importlib.util.spec_from_file_location("dyn_conftest3", Path(__file__).with_name("conftest.py"))
_c = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_c)

OUT = np.radians([90.0, 0.0, 0.0, 0.0, 90.0])  # held straight out
UP = np.radians([90.0, 90.0, 0.0, 90.0, 90.0])  # straight up


def servo_arm(model: str = "MG996R", voltage: float = 4.8, payload: float = 0.0, current: float | None = None) -> Arm:
    d = _c.paper_dict()
    d["servos"] = {f"joint{i}": {"model": model, "voltage_v": voltage} for i in range(1, 6)}
    d["tool"] = {"payload_kg": payload}
    if current is not None:
        d["power"] = {"current_a": current}
    return Arm(ArmParams.from_dict(d))


def test_holding_straight_out_with_and_without_payload() -> None:
    arm = servo_arm()
    r = check_pose(arm, OUT)
    assert r.success and r.worst_joint == "joint2"
    stall = arm.params.joints[1].servo_model.stall_torque
    assert r.margin == pytest.approx(1 - 0.83213 / stall, abs=1e-4)
    heavy = servo_arm(payload=0.1)
    r = check_pose(heavy, OUT)
    assert not r.success and r.stalls and r.worst_joint == "joint2" and r.margin < 0
    assert "joint2" in r.summary() and "would stall" in r.summary()
    assert check_pose(heavy, UP).success  # straight up the shoulder carries nothing
    # a third of stall, the continuous rating of a hobby servo: straight out fails then
    assert not check_pose(arm, OUT, usable_fraction=1 / 3).success


def test_samples_match_an_independent_newton_euler_and_the_current_model() -> None:
    arm = servo_arm(payload=0.05)
    traj = plan_move(UP, np.radians([30.0, 40.0, 30.0, -30.0, 10.0]), arm=arm, torque_check=False)
    r = check_torque(arm, traj, rate_hz=200.0)
    S = traj.sample(r.t)
    dh, inert = arm.params.dh_table, _c.inertials_of(arm.params)
    payload = (0.05, np.zeros(3))
    for k in range(0, len(r.t), 17):
        ref = _c.reference.newton_euler(dh, inert, S.q[k], S.qd[k], S.qdd[k], payload=payload)
        np.testing.assert_allclose(r.torque[k], ref, rtol=1e-9, atol=1e-10)
    m = arm.params.joints[0].servo_model
    expected = m.idle_current + (m.stall_current - m.idle_current) * np.minimum(np.abs(r.torque) / m.stall_torque, 1)
    np.testing.assert_allclose(r.current, expected)
    np.testing.assert_allclose(r.supply_current, expected.sum(axis=1))
    assert r.peak_supply_current == pytest.approx(expected.sum(axis=1).max())
    avail = m.stall_torque * np.clip(1 - np.abs(S.qd) / m.no_load_speed, 0, 1)
    np.testing.assert_allclose(r.available, avail)
    k, j = np.unravel_index(np.argmin(r.margins), r.margins.shape)
    assert r.worst_joint == f"joint{j + 1}" and r.time == r.t[k]


def test_the_torque_speed_curve_and_the_supply_rating() -> None:
    arm = servo_arm()
    traj = plan_move(UP, np.radians([170.0, 90.0, 0.0, 90.0, 90.0]), arm=arm)  # fast base yaw, carried
    r = check_torque(arm, traj)
    assert r.success
    # a slow servo (no-load speed 5 rad/s) asked for the 6 rad/s velocity limit
    d = _c.paper_dict()
    slow_model = {"stall_torque_nm": 1.0, "no_load_speed_rad_s": 5.0, "voltage_v": 5.0}
    d["servos"] = {"joint1": {"model": {**slow_model, "stall_current_a": 1.0, "idle_current_a": 0.0}}}
    slow = Arm(ArmParams.from_dict(d))
    r = check_torque(
        slow,
        plan_move(
            np.radians([10.0, 90.0, 0.0, 90.0, 90.0]),
            np.radians([170.0, 90.0, 0.0, 90.0, 90.0]),
            arm=slow,
            torque_check=False,
        ),
    )
    assert not r.success and r.worst_joint == "joint1" and r.servo_names[1] is None
    k = int(np.argmin(r.margins[:, 0]))
    assert r.margin < -0.1 and abs(r.torque[k, 0]) < 1e-3 and r.available[k, 0] == 0.0
    assert np.isnan(r.margins[:, 1]).all()
    # the supply: 5 idle servos draw 50 mA; holding straight out draws more than 0.5 A
    weak = servo_arm(current=0.5)
    r = check_pose(weak, OUT)
    assert not r.supply_ok and not r.success and r.margin > 0
    assert "over the 0.5 A rating" in r.summary()
    assert check_pose(weak, UP).supply_ok


def test_planners_refuse_a_move_a_servo_cannot_carry() -> None:
    arm = servo_arm(payload=0.1)
    with pytest.raises(TorqueLimitError, match="plan_move: joint2 .*would stall") as e:
        plan_move(UP, OUT, arm=arm)
    assert e.value.report.worst_joint == "joint2"
    traj = plan_move(UP, OUT, arm=arm, torque_check=False)
    assert traj.duration > 0
    with pytest.raises(TorqueLimitError, match="plan_via: joint2"):
        plan_via([UP, np.radians([90.0, 45.0, 0.0, 0.0, 90.0]), OUT], arm=arm)
    plan_via([UP, np.radians([90.0, 45.0, 0.0, 0.0, 90.0]), OUT], arm=arm, torque_check=False)
    # light enough: no error
    plan_move(UP, np.radians([90.0, 80.0, 0.0, 80.0, 90.0]), arm=servo_arm())
    # without servo models nothing is checked
    plan_move(UP, OUT, arm=Arm.default())


def test_the_reusable_move_planner_checks_torque_as_plan_move_does() -> None:
    from arm5_pin.trajectory import MovePlanner

    heavy = servo_arm(payload=0.1)
    for profile in ("scurve", "quintic"):  # the fast path and the general one
        with pytest.raises(TorqueLimitError, match="MovePlanner.plan: joint2 .*would stall"):
            MovePlanner(heavy, profile=profile).plan(UP, OUT)
        assert MovePlanner(heavy, profile=profile, torque_check=False).plan(UP, OUT).duration > 0
    light = MovePlanner(servo_arm())
    assert light.plan(UP, np.radians([90.0, 80.0, 0.0, 80.0, 90.0])).duration > 0
    MovePlanner(Arm.default()).plan(UP, OUT)  # without servo models nothing is checked
    from arm5_pin.trajectory import TrajectoryError

    with pytest.raises(TrajectoryError, match="torque_check"):
        MovePlanner(heavy, torque_check="yes")


def test_cartesian_motions_report_the_torque() -> None:
    q = np.radians([90.0, 80.0, 30.0, -40.0, 90.0])
    light = servo_arm(payload=0.1)
    T0 = light.fk(q)
    T1 = T0.copy()
    T1[2, 3] -= 0.05  # 5 cm down
    m = plan_cartesian(light, T0, T1, q0=q, linear_speed_limit=0.05)
    assert m.success and m.torque is not None and m.torque.success
    assert plan_cartesian(light, T0, T1, q0=q, torque_check=False).torque is None
    heavy = servo_arm(payload=0.6)
    m2 = plan_cartesian(heavy, T0, T1, q0=q, linear_speed_limit=0.05)
    assert m2.path.success and not m2.success and not m2.torque.success
    assert m2.torque.worst_joint == "joint4" and "joint4 (MG996R) would stall" in m2.summary()


def test_ik_reports_reachable_but_not_holdable() -> None:
    heavy = servo_arm(payload=0.1)
    T = heavy.fk(OUT)
    r = solve_ik(heavy, T, "pose", q0=OUT + 0.05)
    assert not r.success and r.status is IKStatus.TORQUE_LIMIT and "joint2" in r.message
    assert np.allclose(heavy.fk(r.q), T, atol=1e-6)  # the pose was reached
    r2 = solve_ik(heavy, T, "pose", q0=OUT + 0.05, ignore_torque=True)
    assert r2.success and r2.status is IKStatus.CONVERGED
    ok = solve_ik(heavy, heavy.fk(UP + np.radians([0, -20, 10, -5, 0])), "pose")
    assert ok.success
