"""Timed Cartesian motions: straight, at rest at both ends, within the tool limits, failures reported."""

from __future__ import annotations

import numpy as np
import pytest

from arm5_pin import Arm, InputError
from arm5_pin.motion.cartesian import plan_cartesian
from arm5_pin.trajectory import TrajectoryError

Q0 = np.radians([90.0, 60.0, -30.0, -20.0, 90.0])


@pytest.fixture(scope="module")
def T0(arm: Arm) -> np.ndarray:
    return arm.fk(Q0)


def _down(T: np.ndarray, dz: float) -> np.ndarray:
    out = T.copy()
    out[2, 3] -= dz
    return out


@pytest.mark.parametrize("profile", ["cubic", "quintic", "trapezoid", "scurve"])
def test_line_is_straight_timed_and_at_rest(arm: Arm, T0: np.ndarray, profile: str) -> None:
    T1 = _down(T0, 0.06)
    m = plan_cartesian(arm, T0, T1, profile=profile, linear_speed_limit=0.05, linear_acceleration_limit=0.2, q0=Q0)
    assert m.success, m.summary()
    assert m.length == pytest.approx(0.06, abs=1e-12) and m.rotation < 1e-9
    t = np.linspace(0.0, m.trajectory.duration, 301)
    s = m.trajectory.sample(t)
    P = arm.fk(s.q)[:, :3, 3]
    off = np.linalg.norm(np.cross(P - T0[:3, 3], [0, 0, 1.0]), axis=1)
    assert off.max() < 1e-5  # m, between the 100 Hz IK samples
    np.testing.assert_allclose(arm.fk(m.trajectory.q_end), T1, atol=1e-6)
    np.testing.assert_allclose(s.qd[[0, -1]], 0.0, atol=1e-9)  # at rest at both ends
    # tool speed within the limit (measured by FK, not taken from the scaling)
    v = np.linalg.norm(np.diff(P, axis=0), axis=1) / np.diff(t)
    assert v.max() <= 0.05 * 1.01


def test_duration_given_and_too_short(arm: Arm, T0: np.ndarray) -> None:
    T1 = _down(T0, 0.05)
    m = plan_cartesian(arm, T0, T1, duration=3.0, q0=Q0)
    assert m.trajectory.duration == pytest.approx(3.0)
    with pytest.raises(TrajectoryError, match="duration: 0.1 s is shorter than"):
        plan_cartesian(arm, T0, T1, duration=0.1, q0=Q0)


def test_arc_through_a_via_point(arm: Arm, T0: np.ndarray) -> None:
    T1 = _down(T0, 0.06)
    via = T0[:3, 3] + [0.0, 0.015, -0.03]
    m = plan_cartesian(arm, T0, T1, kind="arc", via=via, q0=Q0, linear_speed_limit=0.05, linear_acceleration_limit=0.2)
    assert m.success, m.summary()
    assert m.length > 0.06  # longer than the chord
    np.testing.assert_allclose(arm.fk(m.trajectory.q_end), T1, atol=1e-6)
    # every sample is on the circle through the three points
    P = arm.fk(m.path.q)[:, :3, 3]
    a, b, c = T0[:3, 3], via, T1[:3, 3]
    n = np.cross(b - a, c - a)
    assert np.abs((P - a) @ (n / np.linalg.norm(n))).max() < 1e-6  # in the plane
    centre = np.linalg.lstsq(np.c_[2 * (P - a), np.ones(len(P))], (P**2).sum(1) - a @ a, rcond=None)[0][:3]
    r = np.linalg.norm(P - centre, axis=1)
    assert r.max() - r.min() < 1e-5


def test_a_path_out_of_reach_is_reported_where_it_fails(arm: Arm, T0: np.ndarray) -> None:
    T1 = T0.copy()
    T1[:3, 3] = [0.0, 0.7, 0.1]  # beyond the 0.46 m reach
    m = plan_cartesian(arm, T0, T1, q0=Q0, linear_speed_limit=0.5)
    assert not m.success
    k = m.path.first_failure
    assert k is not None and 0 < k < len(m.times)
    assert "first failure at sample" in m.summary()


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"profile": "sine"}, "profile"),
        ({"linear_speed_limit": 0.0}, "linear_speed_limit"),
        ({"angular_acceleration_limit": float("nan")}, "angular_acceleration_limit"),
        ({"rate_hz": -1.0}, "rate_hz"),
        ({"kind": "arc"}, "via"),
        ({"kind": "spiral"}, "kind"),
    ],
)
def test_bad_input(arm: Arm, T0: np.ndarray, kwargs: dict, field: str) -> None:
    with pytest.raises(InputError) as info:
        plan_cartesian(arm, T0, _down(T0, 0.05), **kwargs)
    assert info.value.field == field
