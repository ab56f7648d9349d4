"""The one collision interface: CollisionQuery, the one meaning of free, typed errors for wrong objects.

The consumers (IK, trajectory planners, Cartesian motions, the jog, the panel) take any
:class:`CollisionQuery`; here a second, independent implementation (the tool kept above a floor,
from the arm's own forward kinematics) drives them next to :class:`CollisionChecker`.
"""

from __future__ import annotations

import ast
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import arm5_pin.collision as collision
from arm5_pin import Arm
from arm5_pin.collision import (
    CollisionChecker,
    CollisionInputError,
    CollisionQuery,
    Contact,
    DistanceReport,
    Scene,
    as_query,
    filter_ik,
    free_rows,
    is_free,
)
from arm5_pin.collision.motion import MotionReport
from arm5_pin.collision.query import QUERY_METHODS, CollisionReport, CollisionStatus
from arm5_pin.exceptions import CollisionError, InputError
from arm5_pin.ik import IKInputError, IKStatus, closed_form_solver, solve_ik
from arm5_pin.ik.analytic import free_branches
from arm5_pin.motion import plan_cartesian
from arm5_pin.motion.cartesian import MotionInputError
from arm5_pin.motion.jog import CheckerScene, JogController, JogError
from arm5_pin.trajectory import TrajectoryError, plan_move

UP = np.radians([90, 90, 0, 0, 90])
DOWN = np.radians([90, 0, -30, 0, 90])  # link5 on the paper's table


class ToolAboveFloor:
    """A CollisionQuery of its own: the tool point (``tool0``) must stay above ``z = floor`` (m)."""

    def __init__(self, arm: Arm, floor: float) -> None:
        self.arm, self.floor = arm, floor

    def _height(self, q: np.ndarray) -> np.ndarray:
        Q = np.asarray(q, dtype=float)
        return self.arm.fk(Q)[..., 2, 3] - self.floor

    def in_collision(self, q):
        h = self._height(q)
        return bool(h <= 0) if np.ndim(h) == 0 else h <= 0

    def check(self, q) -> CollisionReport:
        hit = bool(self._height(q) <= 0)
        return CollisionReport(in_collision=hit, contacts=[Contact("tool0", "floor", "tool0", "floor")] if hit else [])

    def distance(self, q) -> DistanceReport:
        d = float(self._height(q))
        return DistanceReport(distance=d, closest=Contact("tool0", "floor", "tool0", "floor", d))

    def check_motion(self, motion, tol=None) -> MotionReport:
        if hasattr(motion, "sample"):
            t = np.linspace(0.0, motion.duration, 200)
            Q = motion.sample(t).q
        else:
            Q = np.asarray(motion, dtype=float)
            t = np.arange(len(Q), dtype=float)
        h = self._height(Q)
        bad = np.flatnonzero(h <= 0)
        if len(bad) == 0:
            return MotionReport(status=CollisionStatus.FREE, min_clearance=float(h.min()), checks=len(Q))
        k = int(bad[0])
        contact = self.check(Q[k]).contacts[0]
        return MotionReport(
            status=CollisionStatus.COLLISION,
            time=float(t[k]),
            q=Q[k],
            contact=contact,
            min_clearance=float(h.min()),
            checks=k + 1,
        )

    def require_free(self, motion, what="motion") -> MotionReport:
        report = self.check_motion(motion)
        if not report.success:
            raise CollisionError(f"{what} collides: {report.contact} at {report.time:.3f}", report)
        return report


@pytest.fixture(scope="module")
def checker(arm: Arm) -> CollisionChecker:
    return CollisionChecker(arm, Scene.paper())


def test_the_checker_and_a_caller_s_own_query_are_collision_queries(arm: Arm, checker: CollisionChecker) -> None:
    assert isinstance(checker, CollisionQuery) and isinstance(ToolAboveFloor(arm, 0.0), CollisionQuery)
    assert as_query(checker) is checker
    assert QUERY_METHODS == ("in_collision", "check", "distance", "check_motion", "require_free")
    assert collision.CollisionQuery is CollisionQuery
    for name in QUERY_METHODS:  # each method documented with its units or its answer
        assert getattr(CollisionQuery, name).__doc__


@pytest.mark.parametrize(
    "wrong",
    ["table", 42, Scene.paper(), object()],
    ids=["str", "int", "scene", "object"],
)
def test_a_wrong_object_is_a_typed_error_naming_what_is_missing(arm: Arm, wrong: object) -> None:
    missing = ", ".join(m for m in QUERY_METHODS if not hasattr(wrong, m))
    with pytest.raises(IKInputError, match=f"checker: expected a CollisionQuery .* without {missing}$"):
        solve_ik(arm, arm.fk(DOWN), checker=wrong)
    with pytest.raises(IKInputError, match="checker: expected a CollisionQuery"):
        closed_form_solver(arm).solve_pose(arm.fk(DOWN), checker=wrong)
    with pytest.raises(TrajectoryError, match=f"checker: .* without {missing}$"):
        plan_move(UP, DOWN, arm=arm, checker=wrong)
    with pytest.raises(MotionInputError, match="checker: expected a CollisionQuery"):
        plan_cartesian(arm, arm.fk(UP), arm.fk(np.radians([80, 90, 0, 0, 90])), mode="position", checker=wrong)
    with pytest.raises(CollisionInputError, match="checker: expected a CollisionQuery"):
        filter_ik(arm, arm.fk(UP), wrong)
    with pytest.raises(JogError, match="checker: expected a CollisionQuery"):
        CheckerScene(wrong)
    if not callable(wrong):
        with pytest.raises(JogError, match="scene: expected a CollisionQuery"):
            JogController(arm, UP, scene=wrong)


def test_a_query_missing_one_method_is_named(arm: Arm) -> None:
    class NoRequire(ToolAboveFloor):
        require_free = None  # type: ignore[assignment]

    with pytest.raises(InputError, match=r"without require_free$"):
        as_query(NoRequire(arm, 0.0))
    with pytest.raises(TrajectoryError, match=r"NoRequire without require_free$"):
        plan_move(UP, DOWN, arm=arm, checker=NoRequire(arm, 0.0))


def test_free_has_one_meaning_everywhere(arm: Arm, checker: CollisionChecker, rng: np.random.Generator) -> None:
    Q = arm.random_configuration(200, rng)
    free = is_free(checker, Q)
    np.testing.assert_array_equal(free, ~checker.in_collision(Q))
    assert 0 < free.sum() < len(Q)
    kept, hit = free_rows(checker, Q)
    np.testing.assert_array_equal(kept, Q[free])
    np.testing.assert_array_equal(hit, ~free)
    np.testing.assert_array_equal(free_branches(Q, checker), Q[free])
    scene = CheckerScene(checker)
    assert [scene.is_free(q) for q in Q[:20]] == free[:20].tolist()
    assert is_free(checker, UP) is True and is_free(checker, DOWN) is False


def test_the_consumers_run_on_a_query_of_their_own(arm: Arm) -> None:
    floor = ToolAboveFloor(arm, 0.05)
    T = arm.fk(DOWN)  # the tool under the floor
    r = solve_ik(arm, T, checker=floor)
    assert r.status is IKStatus.COLLISION and (r.contact.a, r.contact.b) == ("tool0", "floor")
    high = arm.fk(UP)
    assert solve_ik(arm, high, checker=floor).success
    with pytest.raises(CollisionError, match="plan_move collides: tool0 / floor"):
        plan_move(UP, DOWN, arm=arm, checker=floor)
    assert plan_move(UP, np.radians([60, 90, 0, 0, 90]), arm=arm, checker=floor).duration > 0
    res = filter_ik(arm, high, floor)
    assert res.success and not floor.in_collision(res.q)
    jog = JogController(arm, UP, scene=floor)  # a query as the jog's scene: free and clearance from it
    assert jog._is_free(UP) and math.isclose(jog._distance(UP), float(floor._height(UP)))


def test_the_checker_and_its_motion_module_import_one_way() -> None:
    here = Path(collision.__file__).parent
    tree = ast.parse((here / "motion.py").read_text())
    runtime = [
        node.module
        for node in tree.body  # module level, outside `if TYPE_CHECKING:`
        if isinstance(node, ast.ImportFrom) and node.level == 1
    ]
    assert "checker" not in runtime and "query" in runtime
    for module in ("motion", "query", "checker"):  # each imports first in a fresh interpreter
        code = f"import arm5_pin.collision.{module}; import arm5_pin.collision as c; c.CollisionChecker, c.check_motion"
        subprocess.run([sys.executable, "-c", code], check=True)
