"""Via-point splines and trajectories from samples."""

from __future__ import annotations

import numpy as np
import pytest

from arm5_pin.trajectory import (
    CubicSpline,
    QuinticSpline,
    TrajectoryError,
    from_samples,
    motion_limits,
    plan_via,
)

WAYPOINTS = np.radians(
    [
        [10.0, 30.0, 0.0, 20.0, 90.0],
        [60.0, 80.0, -30.0, 40.0, 60.0],
        [90.0, 60.0, -60.0, 70.0, 120.0],
        [120.0, 90.0, -45.0, 60.0, 90.0],
    ]
)
TIMES = np.array([0.0, 0.8, 1.5, 2.6])


@pytest.mark.parametrize("cls", [CubicSpline, QuinticSpline])
def test_spline_passes_through_waypoints_and_is_c2(cls):
    sp = cls(TIMES, WAYPOINTS)
    s = sp.sample(TIMES)
    assert np.abs(s.q - WAYPOINTS).max() < 1e-12
    assert np.abs(s.qd[[0, -1]]).max() < 1e-12  # at rest at the ends
    left, right = sp.sample_one_sided(TIMES, "left"), sp.sample_one_sided(TIMES, "right")
    for f in ("q", "qd", "qdd"):
        assert np.abs(getattr(left, f)[1:-1] - getattr(right, f)[1:-1]).max() < 1e-9
    m = sp.metrics()
    interior = [j for j in m.acceleration_jumps if 0.0 < j.t < sp.duration]
    assert interior == []
    if cls is QuinticSpline:
        assert m.max_acceleration_jump.max() == 0.0  # blends into rest
        assert np.abs(s.qdd[[0, -1]]).max() < 1e-12
    else:
        assert m.max_acceleration_jump.max() > 0.0  # the cubic's end jumps


def test_cubic_spline_end_velocities_and_two_points():
    v0, vf = np.full(5, 0.2), np.full(5, -0.1)
    sp = CubicSpline(TIMES, WAYPOINTS, v0=v0, vf=vf)
    s = sp.sample(np.array([0.0, TIMES[-1]]))
    assert np.abs(s.qd[0] - v0).max() < 1e-12 and np.abs(s.qd[1] - vf).max() < 1e-12
    two = CubicSpline([0.0, 2.0], WAYPOINTS[[0, -1]])
    D = WAYPOINTS[-1] - WAYPOINTS[0]
    assert np.abs(two.sample(1.0).qd - 1.5 * D / 2.0).max() < 1e-12  # the paper's cubic


def test_spline_matches_an_independent_implementation():
    from scipy import interpolate as scipy_interp  # a dev dependency

    ref = scipy_interp.CubicSpline(TIMES, WAYPOINTS, bc_type="clamped")
    sp = CubicSpline(TIMES, WAYPOINTS)
    t = np.linspace(0, TIMES[-1], 333)
    s = sp.sample(t)
    assert np.abs(s.q - ref(t)).max() < 1e-12
    assert np.abs(s.qd - ref(t, 1)).max() < 1e-11
    assert np.abs(s.qdd - ref(t, 2)).max() < 1e-10


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_plan_via_from_arm_limits(arm, kind):
    traj = plan_via(WAYPOINTS, kind=kind, arm=arm)
    lim = motion_limits(arm.nq, arm)
    s = traj.sample(np.linspace(0, traj.duration, 4001))
    tol = 1 + 1e-9
    assert (np.abs(s.qd) <= lim.velocity * tol).all()
    assert (np.abs(s.qdd) <= lim.acceleration * tol).all()
    assert (np.abs(s.qddd) <= lim.jerk * tol).all()
    # as fast as the uniform time scaling allows: some limit is (almost) reached
    m = traj.metrics()
    ratio = max(
        (m.peak_velocity / lim.velocity).max(),
        (m.peak_acceleration / lim.acceleration).max(),
        (m.peak_jerk / lim.jerk).max(),
    )
    assert 0.99 < ratio <= 1.0
    assert np.abs(traj.sample(traj.breaks).q - WAYPOINTS).max() < 1e-12


def test_plan_via_refuses_bad_input(arm):
    with pytest.raises(TrajectoryError, match="^times: too short"):
        plan_via(WAYPOINTS, times=TIMES / 20, arm=arm)
    outside = WAYPOINTS.copy()
    outside[1, 1] = np.radians(200.0)
    with pytest.raises(TrajectoryError, match=r"^waypoints: row 1, joint 2"):
        plan_via(outside, arm=arm)
    with pytest.raises(TrajectoryError, match="^waypoints: rows 1 and 2 are identical"):
        plan_via(WAYPOINTS[[0, 1, 1, 2]], arm=arm)
    with pytest.raises(TrajectoryError, match="^times"):
        plan_via(WAYPOINTS)  # no limits, no times
    with pytest.raises(TrajectoryError, match="^times: must increase"):
        plan_via(WAYPOINTS, times=[0.0, 1.0, 1.0, 2.0])
    with pytest.raises(TrajectoryError, match="^times: expected 4 times"):
        plan_via(WAYPOINTS, times=[0.0, 1.0])
    with pytest.raises(TrajectoryError, match="^waypoints: expected 5 joints"):
        plan_via(WAYPOINTS[:, :4], arm=arm)
    # near a joint limit the spline would overshoot: refused, not clipped
    near = np.radians(
        [
            [90.0, 60.0, 0.0, 0.0, 90.0],
            [90.0, 1.0, 0.0, 0.0, 90.0],
            [90.0, 0.0, 0.0, 0.0, 90.0],
            [90.0, 60.0, 0.0, 0.0, 90.0],
        ]
    )
    with pytest.raises(TrajectoryError, match="^waypoints: the spline leaves joint 2's range"):
        plan_via(near, arm=arm)


def test_from_samples_round_trip():
    sp = QuinticSpline(TIMES, WAYPOINTS)
    t, q = sp.resample(200.0)
    rec = from_samples(t + 5.0, q)  # recorded with a clock offset
    assert rec.start_time == 5.0 and rec.duration == pytest.approx(sp.duration)
    t2, q2 = rec.resample(200.0)
    assert np.abs(q2 - q).max() < 1e-12
    mid = np.linspace(0, sp.duration, 777)
    assert np.abs(rec.sample(mid).q - sp.sample(mid).q).max() < 1e-5
    with_qd = from_samples(t, q, sp.sample(t).qd)
    assert np.abs(with_qd.sample(mid).qd - sp.sample(mid).qd).max() < 1e-3


# -- the range check uses the polynomials' extrema (issue: a waypoint exactly on a limit) ----


def _on_limit_waypoints(arm, rng, k: int = 4) -> np.ndarray:
    """Random in-range waypoints whose interior waypoint has one joint exactly on a limit."""
    W = arm.random_configuration(k, rng)
    i, j = int(rng.integers(1, k - 1)), int(rng.integers(arm.nq))
    W[i, j] = arm.lower[j] if rng.random() < 0.5 else arm.upper[j]
    return W


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_plan_via_never_accepts_a_spline_that_leaves_the_range(arm, kind):
    rng = np.random.default_rng(7)
    accepted = refused = 0
    for _ in range(150):
        W = _on_limit_waypoints(arm, rng)
        try:
            traj = plan_via(W, kind=kind, arm=arm)
        except TrajectoryError as exc:
            assert exc.field == "waypoints" and "leaves joint" in str(exc)
            refused += 1
            continue
        accepted += 1
        q = traj.sample(np.linspace(0.0, traj.duration, 100_001)).q
        assert (q >= arm.lower - 1e-12).all() and (q <= arm.upper + 1e-12).all()
    assert refused > 0  # the case the old 64-samples-per-segment check let through
    # a waypoint on a limit with the spline turning there is accepted (rest at that waypoint)
    W = np.array([arm.neutral(), arm.neutral(), arm.neutral()])
    W[1, 1] = arm.upper[1]
    traj = plan_via(W, kind=kind, arm=arm)
    e = traj.extrema(0)
    assert e.high[1] == pytest.approx(arm.upper[1], abs=1e-12)
    assert e.t_high[1] == pytest.approx(traj.breaks[1], abs=1e-9)


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_extrema_are_exact(arm, kind):
    rng = np.random.default_rng(3)
    for _ in range(5):
        W = arm.random_configuration(5, rng)
        traj = plan_via(W, times=np.cumsum(rng.uniform(0.5, 1.5, 5)), kind=kind)
        t = np.linspace(0.0, traj.duration, 200_001)
        s = traj.sample(t)
        for d, x in enumerate((s.q, s.qd, s.qdd, s.qddd)):
            e = traj.extrema(d)
            span = np.ptp(x, axis=0) + 1e-12
            # never below what samples see, and sampling gets close to it
            assert (e.high >= x.max(axis=0) - 1e-12 * span).all() and (e.low <= x.min(axis=0) + 1e-12 * span).all()
            assert (e.high - x.max(axis=0) <= 1e-3 * span).all() and (x.min(axis=0) - e.low <= 1e-3 * span).all()
        e = traj.extrema(0)
        at = traj.sample(e.t_high).q
        assert np.abs(at[np.arange(traj.n_joints), np.arange(traj.n_joints)] - e.high).max() < 1e-12
    m = traj.metrics()
    assert np.array_equal(m.peak_velocity, traj.extrema(1).peak())
    with pytest.raises(TrajectoryError, match="^derivative"):
        traj.extrema(4)
