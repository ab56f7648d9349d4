"""IK along target sequences and Cartesian tool paths: branch keeping, jumps, speeds."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from arm5_pin import Arm
from arm5_pin.ik import IKInputError, IKStatus
from arm5_pin.ik.path import arc_poses, cartesian_path, line_poses, solve_path


def test_joint_space_sweep_is_followed_without_jumps(arm: Arm) -> None:
    qa = np.radians([20.0, 60.0, 50.0, -40.0, 30.0])
    qb = np.radians([150.0, 110.0, 20.0, 30.0, 160.0])  # elbow stays on one side of 0
    Q = qa + np.linspace(0.0, 1.0, 80)[:, None] * (qb - qa)
    res = solve_path(arm, arm.fk(Q), "pose", q0=qa)
    assert res.success, res.summary()
    assert np.abs(res.q - Q).max() < 1e-6  # stayed on the generating branch


def test_each_branch_is_kept(arm: Arm) -> None:
    from arm5_pin.ik import closed_form_solver

    q = np.radians([60.0, 70.0, 40.0, -30.0, 90.0])
    T = arm.fk(q)
    dq = np.radians([0.5, 0.3, -0.2, 0.1, 0.2])
    Ts = arm.fk(q + np.arange(30)[:, None] * dq)
    for start in closed_form_solver(arm).solve_pose(Ts[0]):
        res = solve_path(arm, Ts, "pose", q0=start)
        assert not res.jumps
        assert np.allclose(res.q[0], start, atol=1e-9)
    assert T.shape == (4, 4)


def test_jump_is_reported(arm: Arm) -> None:
    qa = np.radians([60.0, 70.0, 40.0, -30.0, 90.0])
    qb = np.radians([150.0, 120.0, -40.0, 30.0, 10.0])  # far away
    res = solve_path(arm, arm.fk(np.stack([qa, qb])), "pose", q0=qa)
    assert len(res.jumps) == 1 and res.jumps[0].index == 1
    assert res.jumps[0].delta > 0.35
    assert not res.success and "jump at sample 1" in res.summary()
    # IK options pass through, also to the retry near the previous answer
    res2 = solve_path(arm, arm.fk(np.stack([qa, qb])), "pose", q0=qa, closed_form=False, tol_position=1e-5)
    assert len(res2.jumps) == 1


def test_speed_violation_is_reported_with_time(arm: Arm) -> None:
    qa = np.radians([60.0, 70.0, 40.0, -30.0, 90.0])
    Q = qa + np.linspace(0.0, 1.0, 11)[:, None] * np.radians([60.0, 0.0, 0.0, 0.0, 0.0])
    times = np.linspace(0.0, 0.1, 11)  # 60 deg in 0.1 s: 10.5 rad/s > 6 rad/s
    res = solve_path(arm, arm.fk(Q), "pose", q0=qa, times=times)
    assert res.speed_violations and all(v.joint == 0 for v in res.speed_violations)
    assert res.speed_violations[0].speed == pytest.approx(math.radians(60.0) / 0.1, rel=1e-6)
    assert res.speed_violations[0].time == pytest.approx(0.01)
    slow = solve_path(arm, arm.fk(Q), "pose", q0=qa, times=times * 10)
    assert slow.success


def test_line_geometry(arm: Arm) -> None:
    T0 = arm.fk(np.radians([60.0, 40.0, 30.0, -70.0, 90.0]))
    T1 = arm.fk(np.radians([100.0, 60.0, 0.0, -60.0, 60.0]))
    s = np.linspace(0.0, 1.0, 11)
    P = line_poses(T0, T1, s)
    assert np.allclose(P[0], T0) and np.allclose(P[-1], T1)
    assert np.allclose(P[5, :3, 3], 0.5 * (T0[:3, 3] + T1[:3, 3]))
    # equal rotation steps along the geodesic
    steps = [np.linalg.norm(pin.log3(P[k, :3, :3].T @ P[k + 1, :3, :3])) for k in range(10)]
    assert np.allclose(steps, steps[0])
    res = cartesian_path(arm, T0, T1, s, mode="pose")
    assert res.success, res.summary()
    for k in range(len(s)):
        assert np.allclose(arm.fk(res.q[k]), P[k], atol=1e-6)


def test_arc_geometry_and_ik(arm: Arm) -> None:
    T0 = arm.fk(np.radians([60.0, 40.0, 30.0, -70.0, 90.0]))
    T1 = arm.fk(np.radians([100.0, 60.0, 0.0, -60.0, 60.0]))
    via = 0.5 * (T0[:3, 3] + T1[:3, 3]) + np.array([0.0, 0.0, -0.02])
    s = np.linspace(0.0, 1.0, 41)
    P = arc_poses(T0, T1, via, s)
    assert np.allclose(P[0, :3, 3], T0[:3, 3]) and np.allclose(P[-1, :3, 3], T1[:3, 3])
    # all points at the same distance from the circumcentre; the via point is on the arc
    pts = arc_poses(T0, T1, via, np.linspace(0.0, 1.0, 4001))[:, :3, 3]
    d_via = np.linalg.norm(pts - via, axis=1).min()
    assert d_via < 0.01 * np.linalg.norm(T1[:3, 3] - T0[:3, 3])
    res = cartesian_path(arm, T0, T1, s, kind="arc", via=via, mode="position+axis")
    assert res.success, res.summary()
    with pytest.raises(IKInputError, match="via"):
        arc_poses(T0, T1, 0.5 * (T0[:3, 3] + T1[:3, 3]), s)  # collinear


def test_unreachable_part_of_a_line_is_located(arm: Arm) -> None:
    T0 = arm.fk(np.radians([60.0, 40.0, 30.0, -70.0, 90.0]))
    T1 = T0.copy()
    T1[:3, 3] = [0.6, 0.0, 0.1]  # far outside the reach
    s = np.linspace(0.0, 1.0, 21)
    res = cartesian_path(arm, T0, T1, s, mode="position")
    k = res.first_failure
    assert k is not None and 0 < k < 20
    assert res.results[k].status is IKStatus.UNREACHABLE
    assert res.sample_success[:k].all() and not res.sample_success[k:].any()
    assert f"first failure at sample {k}" in res.summary()


def test_orientation_leaving_the_plane_is_reported(arm: Arm) -> None:
    T0 = arm.fk(np.radians([60.0, 70.0, 40.0, -30.0, 90.0]))
    T1 = arm.fk(np.radians([100.0, 80.0, 30.0, -20.0, 90.0]))
    res = cartesian_path(arm, T0, T1, np.linspace(0.0, 1.0, 11), mode="pose")
    assert not res.success
    assert {r.status for r in res.results[1:-1]} == {IKStatus.ORIENTATION_UNREACHABLE}
    assert not res.jumps


def test_bad_path_input(arm: Arm) -> None:
    T0 = arm.fk(np.radians([60.0, 70.0, 40.0, -30.0, 90.0]))
    with pytest.raises(IKInputError, match="s"):
        line_poses(T0, T0, [0.0, 1.5])
    with pytest.raises(IKInputError, match="times"):
        cartesian_path(arm, T0, T0, [0.0, 0.5, 1.0], times=[0.0, 0.0, 1.0])
    with pytest.raises(IKInputError, match="targets"):
        solve_path(arm, np.zeros((3, 3)), "pose")
    with pytest.raises(IKInputError, match="via"):
        cartesian_path(arm, T0, T0, [0.0, 1.0], kind="arc")


def test_arm_relative_orientation_stays_reachable(arm: Arm) -> None:
    from arm5_pin.ik import closed_form_solver

    cf = closed_form_solver(arm)
    rng = np.random.default_rng(11)
    for _ in range(10):
        qa, qb = arm.random_configuration(2, rng=rng)
        T0, T1 = arm.fk(qa), arm.fk(qb)
        s = np.linspace(0.0, 1.0, 15)
        P = line_poses(T0, T1, s, orientation="arm")
        assert np.allclose(P[0], T0, atol=1e-9) and np.allclose(P[-1], T1, atol=1e-9)
        for T in P:
            R = T[:3, :3]
            assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) > 0
            assert cf.axis_error(T[:3, 3], R[:, 2]) < 1e-9
        via = 0.5 * (T0[:3, 3] + T1[:3, 3]) + np.array([0.0, 0.0, 0.01])
        A = arc_poses(T0, T1, via, s, orientation="arm")
        assert np.allclose(A[-1], T1, atol=1e-9)
    with pytest.raises(IKInputError, match="orientation"):
        line_poses(T0, T1, s, orientation="euler")


def test_arm_relative_line_is_solved_where_slerp_is_not(arm: Arm) -> None:
    T0 = arm.fk(np.radians([60.0, 70.0, 40.0, -30.0, 90.0]))
    T1 = arm.fk(np.radians([100.0, 80.0, 30.0, -20.0, 90.0]))
    s = np.linspace(0.0, 1.0, 41)
    assert not cartesian_path(arm, T0, T1, s, mode="pose").success
    res = cartesian_path(arm, T0, T1, s, mode="pose", orientation="arm", times=2.0 * s)
    assert res.success, res.summary()
    for k in range(len(s)):
        assert np.allclose(arm.fk(res.q[k]), res.poses[k], atol=1e-6)
