"""Torque-limited time-optimal timing: exact on a straight line, optimal against a fine grid, and every
limit held at 1 kHz by the test's own Newton-Euler; the Cartesian planner's ``torque_limited``."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from arm5_pin import Arm, ArmParams
from arm5_pin.dynamics.check import check_torque
from arm5_pin.dynamics.topp import JointPath, TimingError, _coefficients, _parametrize, _times, time_path
from arm5_pin.motion.cartesian import plan_cartesian
from arm5_pin.motion.timing import time_optimal
from arm5_pin.trajectory import TimeScaling

_spec = importlib.util.spec_from_file_location("dyn_conftest4", Path(__file__).with_name("conftest.py"))
_c = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_c)


def _waypoints(arm: Arm, seed: int) -> np.ndarray:
    return arm.random_configuration(5, seed) * 0.5 + arm.neutral() * 0.5


def _torque_limits(arm: Arm, path: JointPath) -> np.ndarray:
    G = np.abs(arm.gravity_torque(path(np.linspace(0, 1, 400)))).max(axis=0)
    return 1.15 * G + 0.02


def test_a_straight_line_is_the_synchronised_trapezoid() -> None:
    arm = Arm.default()
    a, b = arm.neutral(), arm.neutral() + np.array([0.9, -0.4, 0.3, 0.6, -1.2])
    timed = time_path(arm, JointPath.line(a, b), torque_limit=False)
    ts = TimeScaling.from_limits(np.abs(b - a), arm.velocity_limit, arm.acceleration_limit, profile="trapezoid")
    assert timed.duration == pytest.approx(ts.duration, rel=2e-3)
    assert timed.duration >= ts.duration * (1 - 1e-9)  # no faster than the optimum
    np.testing.assert_allclose(timed.sample(timed.duration).q, b, atol=1e-12)
    np.testing.assert_allclose(timed.sample(0.0).qd, 0.0, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 3])
def test_every_limit_holds_at_1khz_by_an_independent_newton_euler(seed: int) -> None:
    arm = Arm.default()
    path = JointPath.spline(_waypoints(arm, seed))
    trq = _torque_limits(arm, path)
    timed = time_path(arm, path, torque_limit=trq)
    t = np.linspace(0.0, timed.duration, int(timed.duration * 1000) + 1)
    S = timed.sample(t)
    assert (np.abs(S.qd) <= arm.velocity_limit * (1 + 1e-9)).all()
    assert (np.abs(S.qdd) <= arm.acceleration_limit * (1 + 1e-9)).all()
    dh, inert = arm.params.dh_table, _c.inertials_of(arm.params)
    tau = np.array([_c.reference.newton_euler(dh, inert, q, v, a) for q, v, a in zip(S.q, S.qd, S.qdd, strict=True)])
    assert (np.abs(tau) <= trq * (1 + 1e-9)).all()
    # the motion follows the path: q(t) = path(s(t)), and the derivatives are consistent
    np.testing.assert_allclose(S.q, path(S.s), atol=1e-12)
    fd = np.gradient(S.q, t, axis=0)
    np.testing.assert_allclose(fd[5:-5], S.qd[5:-5], atol=0.02)
    # some torque limit is active: the timing is torque-limited, not only acceleration-limited
    assert (np.abs(tau) / trq).max() > 0.99
    assert time_path(arm, path, torque_limit=False).duration < timed.duration


def test_the_duration_is_close_to_the_optimum() -> None:
    arm = Arm.default()
    path = JointPath.spline(_waypoints(arm, 0))
    trq = _torque_limits(arm, path)
    d = time_path(arm, path, torque_limit=trq).duration
    grid = np.linspace(0.0, 1.0, 4001)
    co = _coefficients(arm, path, grid, True)
    x, _ = _parametrize(co, grid, arm.velocity_limit, arm.acceleration_limit, trq, np.inf, np.inf, "collocation")
    lower = _times(grid, x)[-1]  # constraints at the grid points only: a lower bound as the grid refines
    assert lower * (1 - 1e-3) <= d <= lower * 1.02


def test_servo_models_bound_the_torque_along_their_speed_line() -> None:
    d = _c.paper_dict()
    d["servos"] = {f"joint{i}": {"model": "MG996R", "voltage_v": 6.0} for i in range(1, 6)}
    d["tool"] = {"payload_kg": 0.05}
    arm = Arm(ArmParams.from_dict(d))
    traj = time_optimal(arm, _waypoints(arm, 1))
    report = check_torque(arm, traj)
    assert report.success and report.margin >= 0.0
    # stop at every corner of a polyline
    W = _waypoints(arm, 2)
    poly = time_optimal(arm, W, corners="stop")
    for w in W:
        k = int(np.argmin(np.linalg.norm(poly.sample(poly.times(1000.0)).q - w, axis=1)))
        assert np.abs(poly.sample(poly.times(1000.0)[k]).qd).max() < 0.05
    assert check_torque(arm, poly).success


def _servo_arm(payload_kg: float = 0.05) -> Arm:
    d = _c.paper_dict()
    d["servos"] = {f"joint{i}": {"model": "MG996R", "voltage_v": 6.0} for i in range(1, 6)}
    d["tool"] = {"payload_kg": payload_kg}
    return Arm(ArmParams.from_dict(d))


@pytest.mark.parametrize("seed", [100, 103])
def test_servo_timing_follows_the_torque_speed_line_and_never_crosses_it(seed: int) -> None:
    arm = _servo_arm()
    path = JointPath.spline(_waypoints(arm, seed))
    constant = time_path(arm, path, line_passes=0)  # constant torque at a speed cap
    line = time_path(arm, path)
    assert line.torque_speed_slope is not None and constant.torque_speed_slope is None
    assert line.duration < 0.9 * constant.duration  # the speed cap is gone: much faster
    assert time_path(arm, path, line_passes=1).duration >= line.duration * (1 - 1e-9)  # a further pass no slower
    # the line at 1 kHz, torques from the test's own Newton-Euler
    models = arm.params.servo_models
    stall = np.array([m.stall_torque for m in models])
    w0 = np.array([m.no_load_speed for m in models])
    t = np.linspace(0.0, line.duration, int(line.duration * 1000) + 1)
    S = line.sample(t)
    dh, inert = arm.params.dh_table, _c.inertials_of(arm.params)
    payload = _c.dh_with_offset_payload(arm)
    tau = np.array(
        [
            _c.reference.newton_euler(dh, inert, q, v, a, payload=payload)
            for q, v, a in zip(S.q, S.qd, S.qdd, strict=True)
        ]
    )
    used = (np.abs(tau) + stall / w0 * np.abs(S.qd)) / stall  # 1: on the line
    assert used.max() <= 1.0 + 1e-9
    assert used.max() > 0.97  # the line is what limits it
    assert (np.abs(S.qd) <= arm.velocity_limit * (1 + 1e-9)).all()
    assert (np.abs(S.qdd) <= arm.acceleration_limit * (1 + 1e-9)).all()
    report = check_torque(arm, line)  # the package's own check: same line, 0 breaks
    assert report.success and report.margin >= 0.0
    # faster than the constant bound allows anywhere: some joint turns beyond that timing's cap
    assert (np.abs(S.qd) > constant.velocity_limit * 1.05).any()


def test_bad_input_and_impossible_paths() -> None:
    arm = Arm.default()
    path = JointPath.spline(_waypoints(arm, 0))
    with pytest.raises(TimingError, match="no path speed|cannot start"):
        time_path(arm, path, torque_limit=0.01)  # below gravity
    with pytest.raises(TimingError, match="grid_points"):
        time_path(arm, path, grid_points=1)
    with pytest.raises(TimingError, match="line_passes"):
        time_path(arm, path, line_passes=-1)
    with pytest.raises(TimingError, match="velocity_limit"):
        time_path(arm, path, velocity_limit=[1.0, 2.0])
    with pytest.raises(TimingError, match="acceleration_limit"):
        time_path(arm, path, acceleration_limit="fast")
    with pytest.raises(TimingError, match="torque_limit"):
        time_path(arm, path, torque_limit=[1.0, 1.0, np.nan, 1.0, 1.0])
    with pytest.raises(TimingError, match="waypoints"):
        JointPath.spline(np.zeros((3, 5)))
    with pytest.raises(TimingError, match="corners"):
        time_optimal(arm, _waypoints(arm, 0), corners="round")


def test_cartesian_motion_timed_within_every_limit() -> None:
    arm = Arm.default()
    q = np.radians([90.0, 80.0, 30.0, -40.0, 90.0])
    T0 = arm.fk(q)
    T1 = T0.copy()
    T1[2, 3] -= 0.05
    fast = plan_cartesian(arm, T0, T1, linear_speed_limit=1.0, linear_acceleration_limit=10.0)
    assert not fast.success and fast.violations  # the quintic breaks the joint accelerations
    m = plan_cartesian(arm, T0, T1, linear_speed_limit=1.0, linear_acceleration_limit=10.0, torque_limited=True)
    assert m.success and not m.violations and "time-optimal" in m.summary()
    slow = plan_cartesian(arm, T0, T1, linear_speed_limit=0.05)
    opt = plan_cartesian(arm, T0, T1, linear_speed_limit=0.05, torque_limited=True)
    assert opt.success and opt.trajectory.duration < slow.trajectory.duration
    t = np.linspace(0.0, opt.trajectory.duration, 1001)
    p = arm.fk(opt.trajectory.sample(t).q)[:, :3, 3]
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(t)
    assert speed.max() <= 0.05 * 1.01  # the tool's speed limit holds (finite differences)
    assert np.abs(p[:, 2] - np.linspace(T0[2, 3], T1[2, 3], 1001)).max() < 0.05  # on its way down
    np.testing.assert_allclose(p[-1], T1[:3, 3], atol=1e-5)
    with pytest.raises(Exception, match="duration"):
        plan_cartesian(arm, T0, T1, torque_limited=True, duration=2.0)
