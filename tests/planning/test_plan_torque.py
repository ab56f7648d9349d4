"""plan_path and the servos' torque: checked by default when the description has servo models,
refused as ``torque_limit`` (the joint named), and timed within the torque on request."""

from __future__ import annotations

import tomllib
from importlib import resources

import numpy as np
import pytest

from arm5_pin import Arm, ArmParams
from arm5_pin.collision import CollisionChecker, Scene
from arm5_pin.dynamics.check import check_torque
from arm5_pin.planning import plan_path
from arm5_pin.planning.plan import PlanningInputError, PlanStatus

UP = np.radians([90.0, 90.0, 0.0, 0.0, 90.0])  # upright: the shoulder carries nothing
OUT = np.radians([90.0, 10.0, 0.0, 0.0, 90.0])  # nearly straight out: the shoulder carries it all


def servo_arm(payload: float) -> Arm:
    d = tomllib.loads(resources.files("arm5_pin").joinpath("data/arm5.toml").read_text("utf-8"))
    d["servos"] = {f"joint{i}": {"model": "MG996R", "voltage_v": 4.8} for i in range(1, 6)}
    d["tool"] = {"payload_kg": payload}
    return Arm(ArmParams.from_dict(d))


def _plan(arm: Arm, **kw):
    return plan_path(arm, UP, OUT, CollisionChecker(arm, Scene()), **kw)


def test_a_motion_the_shoulder_cannot_carry_is_refused_naming_it() -> None:
    heavy = servo_arm(0.15)  # 150 g at the tool: straight out is beyond the MG996R's stall torque
    r = _plan(heavy)
    assert r.status == PlanStatus.TORQUE_LIMIT and not r.success
    assert "joint2" in r.message and "would stall" in r.message
    assert r.torque is not None and not r.torque.success and r.torque.worst_joint == "joint2"
    assert r.path is not None  # the path itself is free: only the servos fail
    # asked not to check, the same plan is solved
    assert _plan(heavy, torque_check=False).status == PlanStatus.SOLVED


def test_at_the_arms_speed_limits_the_servos_fall_short_slower_they_carry_it() -> None:
    arm = servo_arm(0.0)
    # 6 rad/s and 20 rad/s^2 (the description's limits): the MG996R's torque drops with speed
    fast = _plan(arm)
    assert fast.status == PlanStatus.TORQUE_LIMIT and "joint2" in fast.message and "torque_limited=True" in fast.message
    slow = _plan(arm, velocity_limit=0.5, acceleration_limit=1.0)
    assert slow.success and slow.torque is not None and slow.torque.success and slow.torque.margin > 0
    assert check_torque(arm, slow.trajectory).success
    timed = _plan(arm, torque_limited=True)  # or timed within the torque by the planner itself
    assert timed.success and timed.torque.success


def test_without_servo_models_no_torque_is_checked(arm) -> None:
    r = plan_path(arm, UP, OUT, CollisionChecker(arm, Scene()))
    assert r.success and r.torque is None


def test_torque_limited_timing_stays_on_the_path_within_the_torque() -> None:
    arm = servo_arm(0.0)
    r = _plan(arm, torque_limited=True)
    assert r.success and r.torque.success
    t = np.linspace(0.0, r.trajectory.duration, 400)
    Q = r.trajectory.sample(t).q
    a, b = r.path[0], r.path[-1]
    # every sample lies on the straight joint-space segment (one segment: the straight move)
    s = (Q - a) @ (b - a) / ((b - a) @ (b - a))
    np.testing.assert_allclose(Q, a + s[:, None] * (b - a), atol=1e-9)
    assert check_torque(arm, r.trajectory).success


def test_torque_limited_path_the_servos_cannot_hold_is_torque_limit() -> None:
    r = _plan(servo_arm(0.15), torque_limited=True)
    assert r.status == PlanStatus.TORQUE_LIMIT and "joint2" in r.message


@pytest.mark.parametrize("name", ["torque_check", "torque_limited"])
def test_flags_must_be_booleans(arm, name) -> None:
    with pytest.raises(PlanningInputError, match=name):
        plan_path(arm, UP, OUT, CollisionChecker(arm, Scene()), **{name: "yes"})
