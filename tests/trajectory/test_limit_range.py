"""Limits anywhere in their stated range give a valid move or a TrajectoryError, never a crash.

``plan_move(acceleration_limit=1e-300)`` used to raise ZeroDivisionError (and 5e-324 gave NaN
samples): limits outside [MIN_LIMIT, MAX_LIMIT] are refused naming the field, and every limit
inside it, with any move length, profile and synchronisation, gives a finite trajectory that
ends where asked and keeps its limits.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from arm5_pin import Arm
from arm5_pin.trajectory import MovePlanner, SCurveProfile, TimeScaling, TrajectoryError, TrapezoidProfile, plan_move
from arm5_pin.trajectory.errors import MAX_LIMIT, MIN_LIMIT

Q0 = np.zeros(3)
QF = np.array([0.3, -0.2, 0.1])


@pytest.mark.parametrize("value", [1e-300, 5e-324, 1e-7, 1e7, 1e300])
@pytest.mark.parametrize("field", ["velocity_limit", "acceleration_limit", "jerk_limit"])
@pytest.mark.parametrize("profile", ["scurve", "trapezoid", "quintic", "cubic"])
def test_limits_out_of_range_are_refused_naming_the_field(field: str, value: float, profile: str) -> None:
    limits = {"velocity_limit": 1.0, "acceleration_limit": 2.0, field: value}
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow warnings on the way
        with pytest.raises(TrajectoryError, match=rf"^{field}: .*within \[1e-06, 1e\+06\]") as info:
            plan_move(Q0, QF, profile=profile, **limits)
        assert info.value.field == field
        with pytest.raises(TrajectoryError) as info:
            MovePlanner(n_joints=3, profile=profile, **limits).plan(Q0, QF)
        assert info.value.field == field


def test_the_other_entry_points_check_the_range_too() -> None:
    tiny = 1e-300
    calls = [
        ("velocity_limit", lambda: TimeScaling.from_limits(1.0, tiny, 1.0)),
        ("acceleration_limit", lambda: TimeScaling.from_limits(1.0, 1.0, tiny)),
        ("jerk_limit", lambda: TimeScaling.from_limits(1.0, 1.0, 1.0, tiny)),
        ("velocity_limit", lambda: TrapezoidProfile.from_limits(Q0, QF, tiny, 1.0)),
        ("acceleration_limit", lambda: SCurveProfile.from_limits(Q0, QF, 1.0, tiny, 1.0)),
        ("jerk_limit", lambda: SCurveProfile.from_limits(Q0, QF, 1.0, 1.0, [1.0, tiny, 1.0])),
    ]
    for field, call in calls:
        with pytest.raises(TrajectoryError) as info:
            call()
        assert info.value.field == field


def test_the_arm_limits_are_within_the_range() -> None:
    arm = Arm.default()
    assert MIN_LIMIT <= arm.velocity_limit.min() and arm.acceleration_limit.max() * 10 <= MAX_LIMIT


log_limit = st.floats(np.log10(MIN_LIMIT), np.log10(MAX_LIMIT)).map(lambda e: 10.0**e)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    v=log_limit,
    a=log_limit,
    j=log_limit,
    length=st.floats(-12, 2).map(lambda e: 10.0**e),
    profile=st.sampled_from(["scurve", "trapezoid", "quintic", "cubic"]),
    sync=st.sampled_from(["time", "phase"]),
)
def test_any_limits_in_range_give_a_valid_move_or_a_typed_error(
    v: float, a: float, j: float, length: float, profile: str, sync: str
) -> None:
    qf = QF / np.abs(QF).max() * length
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            traj = plan_move(Q0, qf, profile=profile, sync=sync, velocity_limit=v, acceleration_limit=a, jerk_limit=j)
        except TrajectoryError:
            return  # e.g. a move longer than MAX_DURATION
        s = traj.sample(np.linspace(0.0, traj.duration, 201))
    assert np.isfinite(traj.duration) and traj.duration > 0.0
    for x in (s.q, s.qd, s.qdd):
        assert np.isfinite(x).all()
    np.testing.assert_allclose(s.q[-1], qf, rtol=1e-9, atol=1e-12 * length)
    np.testing.assert_allclose(s.q[0], Q0, atol=1e-12 * length)
    assert np.abs(s.qd).max() <= v * (1 + 1e-6)
    assert np.abs(s.qdd).max() <= a * (1 + 1e-6)


@pytest.mark.parametrize("bad", [True, "0.5", np.True_])
def test_waypoints_and_endpoints_refuse_strings_and_booleans(bad: object) -> None:
    from arm5_pin.trajectory import plan_via

    with pytest.raises(TrajectoryError, match=r"^qf: ") as info:
        plan_move([0.0, 0.0], [0.5, bad], duration=1.0)
    assert info.value.field == "qf"
    with pytest.raises(TrajectoryError) as info:
        plan_via([[0.0, 0.0], [0.2, bad], [0.5, 0.5]], times=[0.0, 1.0, 2.0])
    assert info.value.field.startswith("waypoints")
