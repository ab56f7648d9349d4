"""Synchronised multi-joint moves within the arm's limits, cross-checked against ruckig."""

from __future__ import annotations

import math

import numpy as np
import pytest
import ruckig
from hypothesis import given, settings
from hypothesis import strategies as st

from arm5_pin.trajectory import (
    PROFILES,
    MovePlanner,
    SCurveProfile,
    TimeScaling,
    TrajectoryError,
    TrapezoidProfile,
    minimum_duration,
    motion_limits,
    plan_move,
)


def ruckig_duration(q0, qf, v, a, j) -> float:
    """ruckig's time-optimal (time-synchronised) duration for a rest-to-rest move."""
    n = len(q0)
    otg = ruckig.Ruckig(n)
    inp = ruckig.InputParameter(n)
    inp.current_position = list(map(float, q0))
    inp.target_position = list(map(float, qf))
    inp.current_velocity = inp.current_acceleration = [0.0] * n
    inp.target_velocity = inp.target_acceleration = [0.0] * n
    inp.max_velocity = list(map(float, v))
    inp.max_acceleration = list(map(float, a))
    inp.max_jerk = list(map(float, j))
    traj = ruckig.Trajectory(n)
    result = otg.calculate(inp, traj)
    assert result in (ruckig.Result.Working, ruckig.Result.Finished)
    return traj.duration


@settings(max_examples=60)
@given(st.floats(1e-3, 3.0), st.floats(0.1, 8.0), st.floats(0.5, 40.0), st.floats(1.0, 500.0), st.booleans())
def test_single_joint_durations_match_ruckig(D, v, a, j, negative):
    qf = -D if negative else D
    s = SCurveProfile.from_limits([0.3], [0.3 + qf], v, a, j)
    assert s.duration == pytest.approx(ruckig_duration([0.3], [0.3 + qf], [v], [a], [j]), rel=1e-9)
    t = TrapezoidProfile.from_limits([0.3], [0.3 + qf], v, a)
    # infinite jerk: ruckig's second-order (trapezoid) solution
    assert t.duration == pytest.approx(ruckig_duration([0.3], [0.3 + qf], [v], [a], [math.inf]), rel=1e-9)
    # a very large jerk tends to the trapezoid
    assert t.duration == pytest.approx(ruckig_duration([0.3], [0.3 + qf], [v], [a], [a * 1e7]), rel=1e-5)


def test_synchronised_duration_matches_ruckig(rng):
    for _ in range(20):
        q0, qf = rng.uniform(-2, 2, 5), rng.uniform(-2, 2, 5)
        v, a = rng.uniform(0.5, 6, 5), rng.uniform(1, 20, 5)
        j = 10 * a
        p = plan_move(q0, qf, profile="scurve", velocity_limit=v, acceleration_limit=a, jerk_limit=j)
        assert p.duration == pytest.approx(ruckig_duration(q0, qf, v, a, j), rel=1e-9)
        # the slowest joint sets the duration
        single = [SCurveProfile.from_limits([q0[i]], [qf[i]], v[i], a[i], j[i]).duration for i in range(5)]
        assert p.duration == pytest.approx(max(single), rel=1e-15)


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("sync", ["time", "phase"])
def test_arm_limits_never_exceeded_and_joints_start_and_end_together(arm, profile, sync, rng):
    lim = motion_limits(arm.nq, arm)
    for _ in range(5):
        q0, qf = arm.random_configuration(rng=rng), arm.random_configuration(rng=rng)
        p = plan_move(q0, qf, profile=profile, arm=arm, sync=sync)
        t = np.linspace(0.0, p.duration, 3001)
        s = p.sample(t)
        tol = 1 + 1e-9
        assert (np.abs(s.qd) <= lim.velocity * tol).all()
        assert (np.abs(s.qdd) <= lim.acceleration * tol).all()
        assert (np.abs(s.qddd) <= lim.jerk * tol).all()
        assert p.metrics().within(lim.velocity, lim.acceleration, lim.jerk)
        assert np.abs(s.q[0] - q0).max() < 1e-12 and np.abs(s.q[-1] - qf).max() < 1e-12
        assert np.abs(s.qd[[0, -1]]).max() < 1e-12
        # every joint moves for the whole duration: none arrives early
        inside = s.qd[1:-1]
        assert (np.abs(inside) > 0).all()
        assert arm.within_limits(s.q).all()
        # and the limit is reached by at least one joint (the duration is the shortest)
        m = p.metrics()
        ratio = max(
            (m.peak_velocity / lim.velocity).max(),
            (m.peak_acceleration / lim.acceleration).max(),
            (m.peak_jerk / lim.jerk).max(),
        )
        assert ratio == pytest.approx(1.0, rel=1e-6)


def test_phase_sync_is_a_straight_line_in_joint_space(arm, rng):
    q0, qf = arm.random_configuration(rng=rng), arm.random_configuration(rng=rng)
    p = plan_move(q0, qf, profile="scurve", arm=arm, sync="phase")
    s = p.sample(np.linspace(0, p.duration, 501))
    frac = (s.q - q0) / (qf - q0)
    assert np.abs(frac - frac[:, :1]).max() < 1e-9
    assert p.duration >= plan_move(q0, qf, profile="scurve", arm=arm).duration * (1 - 1e-12)


def test_longer_duration_stretches_and_shorter_is_refused(arm):
    q0, qf = arm.neutral(), arm.neutral() + 0.4
    T = minimum_duration(q0, qf, "trapezoid", arm=arm)
    p = plan_move(q0, qf, profile="trapezoid", arm=arm, duration=2 * T)
    assert p.duration == 2 * T
    m = p.metrics()
    assert np.allclose(m.peak_velocity, plan_move(q0, qf, "trapezoid", arm=arm).metrics().peak_velocity / 2)
    with pytest.raises(TrajectoryError, match="duration: .* shorter than"):
        plan_move(q0, qf, profile="trapezoid", arm=arm, duration=0.5 * T)
    with pytest.raises(TrajectoryError, match="duration"):
        plan_move(q0, qf, profile="quintic", arm=arm, duration=0.01)


def test_explicit_limits_override_the_arm(arm):
    q0, qf = arm.neutral(), arm.neutral() + 0.4
    slow = plan_move(q0, qf, arm=arm, velocity_limit=0.1)
    assert slow.metrics().peak_velocity.max() == pytest.approx(0.1)
    assert slow.duration > plan_move(q0, qf, arm=arm).duration
    j = plan_move(q0, qf, arm=arm, jerk_limit=5.0)
    assert j.metrics().peak_jerk.max() == pytest.approx(5.0)


def test_joint_limits_default_jerk(arm):
    lim = motion_limits(arm.nq, arm)
    assert np.array_equal(lim.velocity, arm.velocity_limit)
    assert np.array_equal(lim.jerk, 10.0 * arm.acceleration_limit)
    assert motion_limits(5) is None


def test_time_scaling_profiles():
    for name in PROFILES:
        ts = TimeScaling.from_duration(name, 2.0)
        s = ts.sample(np.array([0.0, 2.0]))
        assert abs(s.s[0]) < 1e-15 and abs(s.s[1] - 1) < 1e-12
        assert np.abs(s.sd).max() < 1e-12
        assert ts.duration == 2.0
    q = TimeScaling.quintic(2.0).sample(np.array([0.0, 2.0]))
    assert np.abs(q.sdd).max() < 1e-12


@pytest.mark.parametrize("profile", PROFILES)
def test_time_scaling_from_path_limits(profile):
    L, v, a, j = 0.25, 0.1, 0.4, 2.0  # m, m/s, m/s^2, m/s^3
    ts = TimeScaling.from_limits(L, v, a, j, profile=profile)
    s = ts.sample(np.linspace(0, ts.duration, 4001))
    tol = 1 + 1e-9
    assert (L * np.abs(s.sd) <= v * tol).all() and (L * np.abs(s.sdd) <= a * tol).all()
    if profile != "trapezoid":
        assert (L * np.abs(s.sddd) <= j * tol).all()
    assert abs(s.s[-1] - 1.0) < 1e-12
    # two quantities (translation and rotation): both respected, the tighter one binds
    both = TimeScaling.from_limits([L, 1.0], [v, 0.2], [a, 1.0], [j, 5.0], profile=profile)
    s2 = both.sample(np.linspace(0, both.duration, 4001))
    assert (np.abs(s2.sd) <= 0.2 * tol).all()
    assert both.duration >= ts.duration


def test_time_scaling_along_is_a_joint_trajectory():
    ts = TimeScaling.scurve(1.0)
    traj = ts.along([0.0, 1.0], [2.0, -1.0])
    s = traj.sample(0.37)
    assert np.allclose(s.q, [0, 1] + np.array([2.0, -2.0]) * ts.sample(0.37).s)


@settings(max_examples=40)
@given(
    st.integers(0, 2**32 - 1), st.sampled_from([1e-4, 1e-2, 0.3, 1.0, 3.0]), st.sampled_from(["scurve", "trapezoid"])
)
def test_reusable_planner_equals_plan_move(arm, seed, scale, profile):
    """MovePlanner's cached constants give the same moves (all S-curve cases, joints at rest)."""
    rng = np.random.default_rng(seed)
    q0 = arm.neutral() + rng.uniform(-0.5, 0.5, 5)
    qf = np.clip(q0 + scale * rng.uniform(-1, 1, 5), arm.lower, arm.upper)
    qf[4] = q0[4]  # one joint does not move
    planner = MovePlanner(arm, profile=profile)
    a = planner.plan(q0, qf)
    b = plan_move(q0, qf, profile=profile, arm=arm)
    assert type(a) is type(b)
    assert a.duration == pytest.approx(b.duration, rel=1e-14)
    t = np.linspace(0, a.duration, 101)
    assert np.abs(a.sample(t).q - b.sample(t).q).max() < 1e-12
    assert np.abs(a.sample(t).qd - b.sample(t).qd).max() < 1e-9


def test_reusable_planner_checks_its_input(arm):
    planner = MovePlanner(arm)
    with pytest.raises(TrajectoryError, match="^qf: joint 2"):
        planner.plan(arm.neutral(), arm.neutral() + np.array([0.0, 2.0, 0.0, 0.0, 0.0]))
    with pytest.raises(TrajectoryError, match="^q0: expected 5 values"):
        planner.plan([0.0], arm.neutral())
    with pytest.raises(TrajectoryError, match="^velocity_limit"):
        MovePlanner(velocity_limit=[1.0, -1.0], acceleration_limit=1.0)
    p = MovePlanner(velocity_limit=[1.0, 2.0], acceleration_limit=4.0, profile="quintic")
    assert p.plan([0.0, 0.0], [1.0, 1.0]).duration == pytest.approx(15 / 8)  # v-limited: 15/8 D/v
