"""Nothing in the trajectory package assumes 5 joints: 3-, 4-, 6- and 7-joint arms (DH descriptions).

Every planner (plan_move with every profile and both synchronisations, MovePlanner, plan_via,
the profiles themselves), TimeScaling, concatenate, resampling, the CSV round trip, metrics and
plots run for these arms, keep every joint within its own limits, and end where they should.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.description.params import ArmParams, DHRow, JointLimits, JointSpec, ServoCalibration
from arm5_pin.trajectory import (
    PROFILES,
    CubicProfile,
    CubicSpline,
    MovePlanner,
    QuinticProfile,
    QuinticSpline,
    SCurveProfile,
    TimeScaling,
    TrapezoidProfile,
    concatenate,
    from_samples,
    hold,
    minimum_duration,
    motion_limits,
    plan_move,
    plan_via,
    read_csv,
)

COUNTS = [3, 4, 6, 7]


def dh_arm(n: int) -> Arm:
    """An n-joint arm from a DH table: a yaw joint, then pitch and roll joints in turn.

    Every joint has its own range, speed and acceleration limit, so a mix-up of joints shows.
    """
    ref = ArmParams.default().joints[0].servo
    joints = []
    for i in range(n):
        dh = DHRow(a=0.0, alpha=math.pi / 2, d=0.1) if i == 0 else DHRow(a=0.08, alpha=(i % 2) * math.pi / 2, d=0.0)
        limits = JointLimits(
            lower=-1.2 - 0.1 * i, upper=1.0 + 0.15 * i, velocity=2.0 + 0.5 * i, acceleration=8.0 + 2.0 * i, effort=1.0
        )
        joints.append(JointSpec(f"j{i + 1}", dh, limits, ServoCalibration(ref.pin, (-1.6, 2.2), (500.0, 2500.0))))
    return Arm(ArmParams(name=f"dh{n}", joints=tuple(joints)))


@pytest.fixture(scope="module", params=COUNTS, ids=[f"{n}-joint" for n in COUNTS])
def arm_n(request) -> Arm:
    return dh_arm(request.param)


def _moves(arm: Arm, k: int = 6) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(arm.nq)
    return [(arm.random_configuration(1, rng)[0], arm.random_configuration(1, rng)[0]) for _ in range(k)]


def _within(traj, arm: Arm, lim, rtol: float = 1e-9) -> None:
    e = traj.extrema(0)
    assert (e.low >= arm.lower - 1e-12).all() and (e.high <= arm.upper + 1e-12).all()
    assert traj.metrics().within(lim.velocity, lim.acceleration, lim.jerk, rtol=rtol)


def test_the_arms_have_the_joint_counts(arm_n):
    assert arm_n.nq == len(arm_n.lower) == len(arm_n.velocity_limit) == arm_n.params.n_joints


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("sync", ["time", "phase"])
def test_plan_move_every_profile(arm_n, profile, sync):
    lim = motion_limits(arm_n.nq, arm_n)
    assert lim.velocity.shape == lim.acceleration.shape == lim.jerk.shape == (arm_n.nq,)
    for q0, qf in _moves(arm_n):
        traj = plan_move(q0, qf, profile=profile, arm=arm_n, sync=sync)
        assert traj.n_joints == arm_n.nq
        s0, s1 = traj.sample(0.0), traj.sample(traj.duration)
        assert np.abs(s0.q - q0).max() < 1e-12 and np.abs(s1.q - qf).max() < 1e-9
        assert np.abs(s0.qd).max() < 1e-12 and np.abs(s1.qd).max() < 1e-9
        _within(traj, arm_n, lim)
        assert minimum_duration(q0, qf, profile=profile, arm=arm_n, sync=sync) == pytest.approx(traj.duration)
        longer = plan_move(q0, qf, profile=profile, arm=arm_n, sync=sync, duration=2.0 * traj.duration)
        assert longer.duration == pytest.approx(2.0 * traj.duration)


def test_the_slowest_joint_sets_the_duration(arm_n):
    """Time-synchronised S-curve: the duration is that of the slowest joint alone."""
    lim = motion_limits(arm_n.nq, arm_n)
    for q0, qf in _moves(arm_n):
        traj = plan_move(q0, qf, arm=arm_n)
        alone = [
            SCurveProfile.from_limits([q0[j]], [qf[j]], lim.velocity[j], lim.acceleration[j], lim.jerk[j]).duration
            for j in range(arm_n.nq)
            if qf[j] != q0[j]
        ]
        assert traj.duration == pytest.approx(max(alone), rel=1e-12)


@pytest.mark.parametrize("profile", ["scurve", "trapezoid", "quintic"])
def test_move_planner_matches_plan_move(arm_n, profile):
    planner = MovePlanner(arm_n, profile=profile)
    assert planner.n_joints == arm_n.nq
    for q0, qf in _moves(arm_n, 4):
        a, b = planner.plan(q0, qf), plan_move(q0, qf, profile=profile, arm=arm_n)
        t = np.linspace(0.0, a.duration, 301)
        assert a.duration == pytest.approx(b.duration, rel=1e-12)
        assert np.abs(a.sample(t).q - b.sample(t).q).max() < 1e-12
    lim = motion_limits(arm_n.nq, arm_n)
    scalar = MovePlanner(velocity_limit=1.0, acceleration_limit=2.0, n_joints=arm_n.nq)
    assert scalar.n_joints == arm_n.nq and scalar.limits.velocity.shape == lim.velocity.shape


def test_profiles_from_a_duration(arm_n):
    q0, qf = _moves(arm_n, 1)[0]
    v = np.linspace(-0.2, 0.2, arm_n.nq)
    for traj in (
        CubicProfile(q0, qf, 1.5, v0=v, vf=-v),
        QuinticProfile(q0, qf, 1.5, v0=v, a0=0.1),
        TrapezoidProfile(q0, qf, 1.5),
        SCurveProfile(q0, qf, 1.5),
        TrapezoidProfile.from_limits(q0, qf, arm_n.velocity_limit, arm_n.acceleration_limit),
    ):
        assert traj.n_joints == arm_n.nq
        assert np.abs(traj.sample(traj.duration).q - qf).max() < 1e-9
        assert np.abs(traj.q_start - q0).max() < 1e-12


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_plan_via(arm_n, kind):
    lim = motion_limits(arm_n.nq, arm_n)
    rng = np.random.default_rng(10 + arm_n.nq)
    mid = 0.5 * (arm_n.lower + arm_n.upper)
    W = mid + 0.4 * (arm_n.upper - arm_n.lower) * rng.uniform(-0.5, 0.5, (4, arm_n.nq))
    traj = plan_via(W, kind=kind, arm=arm_n)
    assert traj.n_joints == arm_n.nq
    assert np.abs(traj.sample(traj.breaks).q - W).max() < 1e-12
    _within(traj, arm_n, lim, rtol=1e-6)
    timed = plan_via(W, times=traj.breaks * 2.0, kind=kind, arm=arm_n)
    assert timed.duration == pytest.approx(2.0 * traj.duration)
    spline = (CubicSpline if kind == "cubic" else QuinticSpline)(traj.breaks, W)
    assert spline.n_joints == arm_n.nq


def test_time_scaling_along_any_number_of_joints(arm_n):
    q0, qf = _moves(arm_n, 1)[0]
    lim = motion_limits(arm_n.nq, arm_n)
    for profile in PROFILES:
        ts = TimeScaling.from_limits(np.abs(qf - q0), lim.velocity, lim.acceleration, lim.jerk, profile=profile)
        traj = ts.along(q0, qf)
        assert traj.n_joints == arm_n.nq
        assert np.abs(traj.sample(traj.duration).q - qf).max() < 1e-9
        _within(traj, arm_n, lim, rtol=1e-6)


def test_concatenate_resample_and_csv_round_trip(arm_n, tmp_path):
    (q0, q1), (_, q2) = _moves(arm_n, 2)
    cycle = concatenate(plan_move(q0, q1, arm=arm_n), hold(q1, 0.25), plan_move(q1, q2, arm=arm_n, profile="quintic"))
    assert cycle.n_joints == arm_n.nq
    t, q = cycle.resample(50.0)
    assert q.shape == (t.size, arm_n.nq) and t[-1] == cycle.duration
    assert np.abs(q[-1] - q2).max() < 1e-9
    names = arm_n.joint_names
    path = cycle.to_csv(tmp_path / "cycle.csv", rate_hz=50.0, joint_names=names, derivatives=True)
    t2, q2_ = read_csv(path, names)
    assert np.array_equal(t2, t) and np.array_equal(q2_, q)
    js = cycle.to_json(rate_hz=50.0, joint_names=names)
    assert js["joint_names"] == names and np.array(js["q"]).shape == q.shape
    replay = from_samples(t2, q2_)
    assert replay.n_joints == arm_n.nq and np.abs(replay.resample(50.0)[1] - q).max() < 1e-12
    m = cycle.metrics()
    assert m.peak_velocity.shape == (arm_n.nq,)
    fig = cycle.plot(joint_names=names)
    assert len(fig.axes[0].get_lines()) == arm_n.nq
