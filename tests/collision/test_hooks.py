"""The collision hooks of the IK, the trajectory planners, the Cartesian motions and IK paths."""

from __future__ import annotations

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.collision import CollisionChecker, Scene, check_motion
from arm5_pin.exceptions import CollisionError
from arm5_pin.ik import IKInputError, IKStatus, cartesian_path, closed_form_solver, solve_ik, solve_path
from arm5_pin.motion import plan_cartesian
from arm5_pin.trajectory import plan_move, plan_via

UP = np.radians([90, 90, 0, 0, 90])
DOWN = np.radians([90, 0, -30, 0, 90])  # link5 on the table


@pytest.fixture(scope="module")
def arm():
    return Arm.default()


@pytest.fixture(scope="module")
def checker(arm):
    return CollisionChecker(arm, Scene.paper())


def test_ik_target_reachable_only_in_collision_names_the_pair(arm, checker) -> None:
    T = arm.fk(DOWN)
    assert solve_ik(arm, T).success  # without a checker: a plain answer
    r = solve_ik(arm, T, checker=checker)
    assert not r.success
    assert r.status is IKStatus.COLLISION and r.status == "collision"
    assert (r.contact.a, r.contact.b) == ("link5", "table")
    assert "link5 / table" in r.message
    assert r.as_dict()["contact"] == ["link5", "table"]


def test_ik_picks_the_free_branch_when_the_nearest_collides(arm, checker) -> None:
    q = np.radians([28.5, 171.4, -62.2, 1.9, 25.9])
    T = arm.fk(q)
    branches = closed_form_solver(arm).solve_pose(T)
    hit = checker.in_collision(branches)
    assert hit[0] and not hit.all()  # the nearest branch collides, another does not
    plain = solve_ik(arm, T, q0=branches[0])
    assert plain.success and checker.in_collision(plain.q)
    r = solve_ik(arm, T, q0=branches[0], checker=checker)
    assert r.success and r.status is IKStatus.CONVERGED
    assert not checker.in_collision(r.q)
    assert np.allclose(arm.fk(r.q), T, atol=1e-6)


def test_closed_form_filters_its_branches(arm, checker) -> None:
    T = arm.fk(np.radians([28.5, 171.4, -62.2, 1.9, 25.9]))
    an = closed_form_solver(arm)
    all_b = an.solve_pose(T)
    free = an.solve_pose(T, checker=checker)
    assert 0 < len(free) < len(all_b)
    assert not checker.in_collision(free).any()
    free2 = an.solve(T[:3, 3], T[:3, 2], T[:3, 0], checker=checker)
    assert np.allclose(free, free2)


def test_ik_free_target_unchanged_and_bad_checker_refused(arm, checker) -> None:
    T = arm.fk(np.radians([35.974, 70.045, -45.072, 54.048, 90]))
    a, b = solve_ik(arm, T), solve_ik(arm, T, checker=checker)
    assert b.success and np.allclose(a.q, b.q)
    with pytest.raises(IKInputError, match="checker"):
        solve_ik(arm, arm.fk(DOWN), checker="table")
    other = CollisionChecker(Arm.default(), Scene.paper())
    with pytest.raises(IKInputError, match="another arm"):
        solve_ik(arm, arm.fk(DOWN), checker=other)


def test_plan_move_and_plan_via_refuse_a_colliding_motion(arm, checker) -> None:
    with pytest.raises(CollisionError, match=r"plan_move collides: link5 / table at t = \d") as exc:
        plan_move(UP, DOWN, arm=arm, checker=checker)
    report = exc.value.report
    assert not report.success and 0 < report.time < plan_move(UP, DOWN, arm=arm).duration
    assert checker.in_collision(report.q) or report.min_clearance <= 1e-4
    ok = plan_move(UP, np.radians([60, 90, 0, 0, 90]), arm=arm, checker=checker)
    assert check_motion(ok, checker).success
    via = np.radians([[90, 90, 0, 0, 90], [90, 45, -20, 0, 90], [90, 0, -30, 0, 90]])
    with pytest.raises(CollisionError, match="plan_via collides: link5 / table"):
        plan_via(via, arm=arm, checker=checker)
    assert plan_via(via[:2], arm=arm, checker=checker).duration > 0


def test_cartesian_motion_and_ik_paths_report_collisions(arm, checker) -> None:
    T0 = arm.fk(np.radians([90, 90, -60, -30, 90]))
    T1 = T0.copy()
    T1[2, 3] = -0.02  # the tool 2 cm into the table
    m = plan_cartesian(arm, T0, T1, mode="position", checker=checker)
    assert m.collision is not None and not m.collision.success and not m.success
    assert "collision link" in m.summary() and "table" in m.summary()
    plain = plan_cartesian(arm, T0, T1, mode="position")
    assert plain.collision is None
    res = cartesian_path(arm, T0, T1, np.linspace(0, 1, 11), mode="position", checker=checker)
    assert not res.collision.success and not res.success and "table" in res.summary()
    T2 = T0.copy()
    T2[2, 3] += 0.03  # up, away from everything
    good = solve_path(arm, np.stack([T0, T2]), "position", checker=checker)
    assert good.collision.success and good.success
