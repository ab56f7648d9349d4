"""Resolved-rate IK: the twist is met, singularities are damped, speeds are scaled, limits hold."""

from __future__ import annotations

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.ik import IKInputError
from arm5_pin.ik.rate import jog_step, resolved_rate


def test_position_rate_is_exact_and_inverse_of_velocity(arm: Arm) -> None:
    for q in arm.random_configuration(50, rng=5):
        if arm.singular_values(q)[-1] < 0.05:
            continue
        v = np.array([0.01, -0.02, 0.015])
        r = resolved_rate(arm, q, v, mode="position")
        assert np.allclose(arm.velocity(q, r.qd).linear, v, atol=1e-9)
        assert r.scale == 1.0 and not r.blocked


def test_pose_mode_meets_a_feasible_twist(arm: Arm) -> None:
    q = np.radians([60.0, 70.0, 40.0, -30.0, 90.0])
    qd = np.array([0.1, -0.2, 0.3, 0.1, -0.4])
    tw = arm.velocity(q, qd)
    r = resolved_rate(arm, q, tw.linear, tw.angular, mode="pose")
    assert np.allclose(r.qd, qd, atol=1e-8)
    r = resolved_rate(arm, q, tw.linear, tw.angular, mode="position+axis")
    # the roll is free in this mode; the approach axis turns as asked
    assert np.allclose(arm.velocity(q, r.qd).linear, tw.linear, atol=1e-8)
    z = arm.fk(q)[:3, 2]
    assert np.allclose(np.cross(arm.velocity(q, r.qd).angular, z), np.cross(tw.angular, z), atol=1e-8)


def test_scaled_not_exceeding_speed_limits(arm: Arm) -> None:
    q = np.radians([60.0, 70.0, 40.0, -30.0, 90.0])
    v = np.array([3.0, 1.5, 0.0])
    r = resolved_rate(arm, q, v, mode="position")
    assert r.scale < 1.0
    assert np.all(np.abs(r.qd) <= arm.velocity_limit + 1e-12)
    assert np.isclose(np.max(np.abs(r.qd) / arm.velocity_limit), 1.0)
    assert np.allclose(arm.velocity(q, r.qd).linear, r.scale * v, atol=1e-9)  # direction kept


def test_damped_near_singularity(arm: Arm) -> None:
    q = np.radians([60.0, 90.0, 0.0, 0.0, 90.0])  # elbow stretched
    r = resolved_rate(arm, q, [0.0, 0.0, 0.05], [0.1, 0.0, 0.0], mode="pose")
    assert r.damped and np.all(np.isfinite(r.qd))
    assert np.all(np.abs(r.qd) <= arm.velocity_limit)


def test_limits_block_and_jog_stays_inside(arm: Arm) -> None:
    q = np.radians([0.0, 70.0, 40.0, -30.0, 90.0])  # joint 1 at its lower limit
    r = resolved_rate(arm, q, [0.0, -0.05, 0.0], mode="position", dt=0.02)  # needs negative yaw
    assert 0 in r.blocked and r.qd[0] == 0.0
    qk = q.copy()
    for _ in range(200):
        qk, _ = jog_step(arm, qk, [0.05, -0.05, -0.05], dt=0.02)
        assert arm.within_limits(qk, tol=0.0)


def test_bad_input(arm: Arm) -> None:
    q = np.radians([60.0, 70.0, 40.0, -30.0, 90.0])
    with pytest.raises(IKInputError, match="linear"):
        resolved_rate(arm, q, [np.nan, 0.0, 0.0])
    with pytest.raises(IKInputError, match="mode"):
        resolved_rate(arm, q, [0.0, 0.0, 0.0], mode="6d")
    with pytest.raises(ValueError, match="q"):
        resolved_rate(arm, q[:3], [0.0, 0.0, 0.0])
    with pytest.raises(IKInputError, match="dt"):
        resolved_rate(arm, q, [0.0, 0.0, 0.0], dt=0.0)
