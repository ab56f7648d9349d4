"""Continuous motion checks (no tunnelling through thin obstacles) and collision-free IK answers."""

from __future__ import annotations

import numpy as np
import pytest

from arm5_pin.collision import CollisionChecker, CollisionInputError, Scene, check_motion, filter_ik
from arm5_pin.trajectory import plan_move

A = np.radians([20, 90, 0, 0, 90])
B = np.radians([160, 90, 0, 0, 90])


@pytest.fixture(scope="module")
def thin(arm) -> CollisionChecker:
    """A 2 mm sheet in the plane x = 0, in front of the arm (y > 0.1), which the yaw A -> B sweeps through."""
    scene = Scene()
    scene.add_box("sheet", (0.002, 0.3, 0.4), (0.0, 0.25, 0.3))
    return CollisionChecker(arm, scene)


def test_thin_sheet_between_two_free_samples(thin: CollisionChecker) -> None:
    assert not thin.in_collision(A) and not thin.in_collision(B)
    # a fixed step of 40 degrees of yaw would jump over the sheet: both samples around it are free
    q_before, q_after = np.radians([70, 90, 0, 0, 90]), np.radians([110, 90, 0, 0, 90])
    assert not thin.in_collision(q_before) and not thin.in_collision(q_after)
    report = check_motion(np.stack([q_before, q_after]), thin)
    assert not report.success and report.contact.b == "sheet"
    assert report.q[0] < np.radians(90)  # the first contact, before the sheet's plane
    assert 0 < report.time < 1


def test_path_reports_first_collision(thin: CollisionChecker) -> None:
    path = np.stack([A, np.radians([40, 90, 0, 0, 90]), B])
    report = check_motion(path, thin)
    assert not report.success and 1.0 < report.time < 2.0  # on the second segment
    assert report.contact.b == "sheet" and thin.in_collision(report.q) or thin.distance(report.q).distance <= 1e-4
    assert report.min_clearance <= 1e-4


def test_trajectory_reports_time_and_pair(arm, thin: CollisionChecker) -> None:
    traj = plan_move(A, B, arm=arm)
    report = check_motion(traj, thin)
    assert not report.success and 0 < report.time < traj.duration
    q = traj.sample(np.array([report.time])).q[0]
    np.testing.assert_allclose(report.q, q)
    assert thin.distance(q).distance <= 1e-4
    # just before: free with a clearance
    assert thin.distance(traj.sample(np.array([report.time - 0.02])).q[0]).distance > 0


def test_free_motion_and_its_clearance(arm) -> None:
    checker = CollisionChecker(arm, Scene.paper())
    traj = plan_move(np.radians([60, 100, -20, 10, 90]), np.radians([120, 100, -20, 10, 90]), arm=arm)
    report = check_motion(traj, checker)
    assert report.success and report.time is None and report.min_clearance > 0
    t, Q = traj.resample(1000.0)
    assert report.min_clearance <= checker.distance(Q)[0].min() + 1e-9
    assert "free" in str(report)


def test_bad_motion(thin: CollisionChecker) -> None:
    with pytest.raises(CollisionInputError, match="motion"):
        check_motion(np.zeros((3, 4)), thin)
    with pytest.raises(CollisionInputError, match="^tol: "):
        check_motion(np.stack([A, B]), thin, tol=0)


def test_filter_ik_drops_colliding_branches(arm) -> None:
    q_goal = np.radians([0, 40, 80, 0, 90])
    T = arm.fk(q_goal)
    free = filter_ik(arm, T, CollisionChecker(arm))
    assert free.success and free.candidates >= 2  # elbow up and down
    assert np.allclose(arm.fk(free.q), T, atol=1e-6)
    # a ball around the elbow of one branch leaves the other
    elbow = arm.frame_pose(free.solutions[0], "link3")[:3, 3]
    scene = Scene()
    scene.add_sphere("ball", 0.03, elbow)
    checker = CollisionChecker(arm, scene)
    res = filter_ik(arm, T, checker)
    assert res.success and not checker.in_collision(res.q)
    assert not np.allclose(res.q, free.solutions[0])


def test_filter_ik_collision_status(arm) -> None:
    T = arm.fk(np.radians([45, 60, 30, -40, 90]))
    scene = Scene()
    scene.add_sphere("ball", 0.03, T[:3, 3])  # at the target itself
    res = filter_ik(arm, T, CollisionChecker(arm, scene))
    assert res.status == "collision" and res.q is None and res.contact.b == "ball"
    far = np.eye(4)
    far[:3, 3] = (2.0, 0.0, 0.0)
    assert filter_ik(arm, far, CollisionChecker(arm)).status == "unreachable"


def test_swept_bound_holds(arm, rng: np.random.Generator) -> None:
    """No point of a shape moves farther than the bound sum_j R_j |dq_j| (checked on sampled surface points)."""
    checker = CollisionChecker(arm)
    spheres = checker.spheres
    gm = checker.geometry_model
    frames = [arm.model.frames[go.parentFrame].name for go in gm.geometryObjects]
    points = [rng.normal(size=(20, 3)) for _ in frames]
    points = [0.02 * p / np.linalg.norm(p, axis=1, keepdims=True) for p in points]  # on the rods' surfaces
    for _ in range(50):
        qa = arm.random_configuration(rng=rng)
        qb = np.clip(qa + rng.normal(scale=0.3, size=5), arm.lower, arm.upper)
        bound = spheres.swept(qa, qb)
        for go, name, p in zip(gm.geometryObjects, frames, points, strict=True):
            local = (go.placement.homogeneous[:3, :3] @ p.T).T + go.placement.translation
            Ta, Tb = arm.frame_pose(qa, name), arm.frame_pose(qb, name)
            moved = np.linalg.norm((local @ Tb[:3, :3].T + Tb[:3, 3]) - (local @ Ta[:3, :3].T + Ta[:3, 3]), axis=1)
            assert moved.max() <= bound + 1e-12


def test_sweep_free(thin: CollisionChecker) -> None:
    from arm5_pin.collision.motion import sweep_free

    q_before, q_after = np.radians([70, 90, 0, 0, 90]), np.radians([110, 90, 0, 0, 90])
    free, n = sweep_free(np.stack([q_before, q_after]), thin, 0.002)
    assert not free and n > 1
    away = np.stack([np.radians([20, 90, 0, 0, 90]), np.radians([50, 90, 0, 0, 90])])
    free, n = sweep_free(away, thin, 0.002)
    assert free and n > 10 and check_motion(away, thin).success
    assert all(r.security_margin == 0 for r in thin.geometry_data.collisionRequests)  # restored
