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
