"""plan_path: known answers, statuses, determinism, and every returned trajectory re-checked at 1 kHz with coal."""

from __future__ import annotations

import functools
import importlib.util
import sysconfig
from pathlib import Path

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.collision import CollisionChecker, Scene, check_motion
from arm5_pin.planning import PlanningInputError, PlanStatus, plan_path

Q0 = np.radians([30, 90, 0, 0, 90])
Q1 = np.radians([150, 90, 0, 0, 90])


def _recheck_1khz(checker: CollisionChecker, traj) -> float:
    """The test's own check: coal at 1 kHz along the trajectory; returns the smallest distance (m)
    at 40 Hz (a distance between triangle meshes takes milliseconds)."""
    _, Q = traj.resample(1000.0)
    assert not checker.in_collision(Q).any()
    return float(checker.distance(Q[::25])[0].min())


@pytest.fixture(scope="module")
def crate(arm) -> CollisionChecker:
    """A crate that the straight joint-space move Q0 -> Q1 (a yaw of the upright arm) passes through."""
    scene = Scene.paper()
    scene.add_box("crate", (0.06, 0.06, 0.5), (0.0, 0.12, 0.25))
    return CollisionChecker(arm, scene)


def test_box_across_the_straight_move_is_planned_around(arm, crate: CollisionChecker) -> None:
    straight = check_motion(np.stack([Q0, Q1]), crate)
    assert not straight.success and straight.contact.b == "crate"
    r = plan_path(arm, Q0, Q1, crate, seed=1)
    assert r.status == PlanStatus.SOLVED and r.success and r.planner == "rrtconnect"
    np.testing.assert_allclose(r.path[0], Q0)
    np.testing.assert_allclose(r.path[-1], Q1)
    assert len(r.path) >= 3 and r.length > np.linalg.norm(Q1 - Q0)
    assert r.report.success and r.checks > 0 and r.exact_checks > 0 and 0 < r.planning_time <= r.total_time
    assert _recheck_1khz(crate, r.trajectory) > 0
    np.testing.assert_allclose(r.trajectory.sample(np.array([r.trajectory.duration])).q[0], Q1, atol=1e-9)
    # within the arm's limits
    m = r.trajectory.metrics()
    assert m.within(arm.velocity_limit, arm.acceleration_limit)


def test_deterministic_for_a_seed(arm, crate: CollisionChecker) -> None:
    a = plan_path(arm, Q0, Q1, crate, seed=3)
    b = plan_path(arm, Q0, Q1, crate, seed=3)
    np.testing.assert_array_equal(a.path, b.path)
    assert a.checks == b.checks
    # nor do the plans in between change it (other planners and seeds on the same checker)
    plan_path(arm, Q0, Q1, crate, seed=4, planner="prm", time_limit=0.2)
    plan_path(arm, Q1, Q0, crate, seed=5)
    c = plan_path(arm, Q0, Q1, crate, seed=3)
    np.testing.assert_array_equal(a.path, c.path)
    assert a.checks == c.checks


_TWICE = """
import hashlib
import numpy as np
from arm5_pin import Arm
from arm5_pin.collision import CollisionChecker, Scene
from arm5_pin.planning import plan_path
arm = Arm.default()
scene = Scene.paper()
scene.add_box("crate", (0.06, 0.06, 0.5), (0.0, 0.12, 0.25))
checker = CollisionChecker(arm, scene)
q0, q1 = np.radians([30, 90, 0, 0, 90]), np.radians([150, 90, 0, 0, 90])
for seed in (0, 0, 5):
    print(hashlib.sha1(plan_path(arm, q0, q1, checker, seed=seed).path.tobytes()).hexdigest())
"""


def test_deterministic_across_processes() -> None:
    """The same seed gives the same path in a fresh process, whether or not OMPL planned before."""
    import subprocess
    import sys

    runs = [subprocess.Popen([sys.executable, "-c", _TWICE], stdout=subprocess.PIPE, text=True) for _ in range(2)]
    # a cold numba cache compiles the planner's kernels in each process first: minutes on a busy machine
    out = [r.communicate(timeout=540)[0].split() for r in runs]
    assert all(r.returncode == 0 for r in runs)
    assert out[0] == out[1] and len(out[0]) == 3
    assert out[0][0] == out[0][1] != out[0][2]


def test_free_straight_move(arm) -> None:
    checker = CollisionChecker(arm, Scene.paper())
    r = plan_path(arm, Q0, Q1, checker)
    assert r.success and r.planner == "straight" and len(r.path) == 2


def test_start_and_goal_in_collision(arm, crate: CollisionChecker) -> None:
    below = np.radians([90, 0, 0, 0, 90])  # tool under the table
    r = plan_path(arm, below, Q1, crate)
    assert r.status == PlanStatus.START_IN_COLLISION and r.contact.b == "table" and r.trajectory is None
    r = plan_path(arm, Q0, below, crate)
    assert r.status == PlanStatus.GOAL_IN_COLLISION and r.contact.b == "table"


def test_tool_target_goal(arm, crate: CollisionChecker) -> None:
    T = arm.fk(Q1)
    r = plan_path(arm, Q0, T, crate, seed=2)
    assert r.success
    np.testing.assert_allclose(arm.fk(r.path[-1]), T, atol=1e-6)
    assert _recheck_1khz(crate, r.trajectory) > 0
    # a tool target inside an obstacle: every IK answer collides
    scene = Scene()
    scene.add_sphere("ball", 0.03, T[:3, 3])
    r = plan_path(arm, Q0, T, CollisionChecker(arm, scene))
    assert r.status == PlanStatus.GOAL_IN_COLLISION and r.contact.b == "ball"
    far = np.eye(4)
    far[:3, 3] = (1.0, 0.0, 0.0)
    assert plan_path(arm, Q0, far, crate).status == PlanStatus.GOAL_UNREACHABLE


def test_unsolvable_gives_no_path(arm) -> None:
    """A wall in the plane x = 0 with only a small window around the base: the arm cannot cross it."""
    scene = Scene.paper()
    scene.add_box("wall_left", (0.01, 0.54, 0.62), (0.0, 0.33, 0.29))
    scene.add_box("wall_right", (0.01, 0.54, 0.62), (0.0, -0.33, 0.29))
    scene.add_box("lintel", (0.01, 0.12, 0.44), (0.0, 0.0, 0.38))  # the window: |y| < 0.06 m, z < 0.16 m
    checker = CollisionChecker(arm, scene)
    start, goal = np.radians([10, 45, 30, 30, 90]), np.radians([170, 45, 30, 30, 90])
    assert not checker.in_collision(start) and not checker.in_collision(goal)
    r = plan_path(arm, start, goal, checker, time_limit=0.3)
    assert r.status == PlanStatus.NO_PATH and r.trajectory is None and r.path is None
    assert "no path" in r.message and r.checks > 0


def _cluttered(seed: int) -> Scene:
    scene = Scene.paper()
    r = np.random.default_rng(seed)
    for k in range(5):
        scene.add_box(f"box{k}", r.uniform(0.03, 0.08, 3), r.uniform([-0.3, -0.3, 0.05], [0.3, 0.3, 0.4]))
    return scene


def test_random_queries_in_clutter(arm) -> None:
    checker = CollisionChecker(arm, _cluttered(11))
    rng = np.random.default_rng(5)
    Q = arm.random_configuration(400, rng)
    free = Q[~checker.in_collision(Q)]
    solved = 0
    for k in range(6):
        r = plan_path(arm, free[2 * k], free[2 * k + 1], checker, seed=k, time_limit=2.0)
        assert r.status in (PlanStatus.SOLVED, PlanStatus.NO_PATH)
        if r.success:
            solved += 1
            assert _recheck_1khz(checker, r.trajectory) > 0
    assert solved >= 5


@pytest.mark.slow
def test_many_random_queries_in_clutter(arm) -> None:
    checker = CollisionChecker(arm, _cluttered(12))
    rng = np.random.default_rng(6)
    Q = arm.random_configuration(1000, rng)
    free = Q[~checker.in_collision(Q)]
    results = [plan_path(arm, free[2 * k], free[2 * k + 1], checker, seed=k, time_limit=2.0) for k in range(30)]
    for r in results:
        if r.success:
            _recheck_1khz(checker, r.trajectory)
    assert sum(r.success for r in results) >= 28


def test_bad_input(arm, crate: CollisionChecker) -> None:
    with pytest.raises(PlanningInputError, match="planner"):
        plan_path(arm, Q0, Q1, crate, planner="astar")
    with pytest.raises(PlanningInputError, match="time_limit"):
        plan_path(arm, Q0, Q1, crate, time_limit=0)
    with pytest.raises(PlanningInputError, match="^q0: "):
        plan_path(arm, np.radians([-30, 90, 0, 0, 90]), Q1, crate)
    with pytest.raises(PlanningInputError, match="clearance"):
        plan_path(arm, Q0, Q1, crate, clearance=0.0)
    with pytest.raises(PlanningInputError, match="checker"):
        plan_path(arm, Q0, Q1, object())


@pytest.mark.parametrize(
    "goal", ["home", b"home", True, None, [1.0, 2.0], np.zeros((2, 2)), [0.1, "x", 0.2], [np.nan] * 5, {"q": 1}]
)
def test_a_goal_that_is_no_configuration_or_target_is_refused_by_name(arm, crate: CollisionChecker, goal) -> None:
    """``goal="home"`` (plan_path knows no named poses), wrong shapes, NaN: a typed error naming ``goal``."""
    with pytest.raises(PlanningInputError, match="^goal: ") as err:
        plan_path(arm, Q0, goal, crate)
    assert err.value.field == "goal"
    if isinstance(goal, str):
        assert "'home'" in str(err.value) and "named poses" in str(err.value)


def test_a_bad_start_is_refused_by_name(arm, crate: CollisionChecker) -> None:
    from arm5_pin.exceptions import InputError

    for bad in ("home", [0.0] * 4, [np.inf, 0, 0, 0, 0]):
        with pytest.raises(InputError, match="^q0: ") as err:
            plan_path(arm, bad, Q1, crate)
        assert err.value.field == "q0"
    with pytest.raises(PlanningInputError, match="^goal: outside the joint limits"):
        plan_path(arm, Q0, np.radians([-30, 90, 0, 0, 90]), crate)


@pytest.mark.parametrize("planner", ["rrt", "aorrtc"])
def test_other_planners(arm, crate: CollisionChecker, planner: str) -> None:
    r = plan_path(arm, Q0, Q1, crate, planner=planner, seed=1, time_limit=2.0)
    assert r.success and r.planner == planner
    assert _recheck_1khz(crate, r.trajectory) > 0


def test_goal_touching_counts_as_collision(arm) -> None:
    up = np.radians([90, 90, 0, 0, 90])
    tip = arm.fk(up)[:3, 3]  # the tool points along +y; its shape ends 5 mm beyond tool0
    scene = Scene()
    scene.add_sphere("ball", 0.02, tip + [0.0, 0.025 + 5e-5, 0.0])  # 0.05 mm from the tool shape
    checker = CollisionChecker(arm, scene)
    assert not checker.in_collision(up) and 0 < checker.distance(up).distance < 1e-4
    r = plan_path(arm, Q0, up, checker)
    assert r.status == PlanStatus.GOAL_IN_COLLISION and r.contact.b == "ball"


def test_times_are_reported(arm, crate: CollisionChecker) -> None:
    r = plan_path(arm, Q0, Q1, crate, seed=1)
    assert 0 < r.planning_time and r.verify_time > 0 and r.planning_time + r.verify_time <= r.total_time
    assert 0 < r.planning_cpu and r.verify_cpu >= 0


def _other_scene(arm) -> Scene:
    """A table under the arm (its first two links stand on it), a post and a ball beside it, placed
    by the arm's reach (the farthest its tool gets in random configurations)."""
    reach = float(np.max(np.linalg.norm(arm.fk(arm.random_configuration(300, 0))[:, :3, 3], axis=1)))
    scene = Scene()
    scene.add_plane("table", z=-0.02, allow=list(arm.link_frames[:2]))
    scene.add_box("post", (0.15 * reach, 0.15 * reach, 2 * reach), (0.6 * reach, 0.0, reach))
    scene.add_sphere("ball", 0.2 * reach, (-0.45 * reach, 0.45 * reach, 0.5 * reach))
    return scene


def _plans_and_rechecks(arm, seed: int) -> int:
    """Plans 6 queries in :func:`_other_scene`, re-checks every answer at 1 kHz; returns how many needed OMPL."""
    checker = CollisionChecker(arm, _other_scene(arm))
    rng = np.random.default_rng(seed)
    Q = arm.random_configuration(600, rng)
    free = Q[checker.distance(Q)[0] > 1e-3]
    # goals up to 1.5 rad (or m) per joint from their starts: far random pairs of a long-range arm
    # next to a table are often in parts of the free space that no motion joins
    goals = np.clip(free + rng.uniform(-1.5, 1.5, free.shape), arm.lower, arm.upper)
    ok = checker.distance(goals)[0] > 1e-3
    starts, goals = free[ok][:120], goals[ok][:120]
    # three whose straight move collides (OMPL must plan them) and three others
    blocked = np.array(
        [not check_motion(np.stack([a, b]), checker).success for a, b in zip(starts, goals, strict=True)]
    )
    pick = np.concatenate([np.flatnonzero(blocked)[:3], np.flatnonzero(~blocked)[:3]])
    assert len(pick) == 6
    starts, goals = starts[pick], goals[pick]
    solved, planned = 0, 0
    for k, (q0, q1) in enumerate(zip(starts, goals, strict=True)):
        r = plan_path(arm, q0, q1, checker, seed=k, time_limit=2.0)
        assert r.status in (PlanStatus.SOLVED, PlanStatus.NO_PATH), r.message
        if r.success:
            solved += 1
            planned += r.planner != "straight"
            assert _recheck_1khz(checker, r.trajectory) > 0
            np.testing.assert_allclose(r.path[0], q0, atol=1e-12)
            np.testing.assert_allclose(r.path[-1], q1, atol=1e-12)
    assert solved >= 5 and planned >= 2
    return planned


def test_other_joint_counts_plan_around_the_scene(other_arm) -> None:
    """DH arms of 3, 4, 6 and 7 joints: the sphere model, OMPL's space and the timing follow the arm."""
    _plans_and_rechecks(other_arm, 21)


_spec = importlib.util.spec_from_file_location("mesh_check", Path(__file__).with_name("mesh_check.py"))
mesh_check = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(mesh_check)
ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
#: name -> (URDF, Arm.from_urdf arguments, SRDF that the arm finds beside its URDF or None)
URDF_ARMS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", {"tip": "tool0"}, "ur_description/srdf/ur5.srdf"),
    "panda": ("panda_description/urdf/panda.urdf", {"tip": "panda_hand_tcp"}, "panda_description/srdf/panda.srdf"),
    "so100": ("so_arm_description/urdf/so100.urdf", {"tip": "gripper", "locked": {"gripper": 0.4}}, None),
}


@functools.cache
def urdf_arm(name: str) -> Arm:
    urdf, kwargs, _ = URDF_ARMS[name]
    return Arm.from_urdf(ROBOTS / urdf, **kwargs)


def _plans_on_meshes(name: str, count: int, blocked_wanted: int, seed: int) -> list:
    """Plans ``count`` random free queries (``blocked_wanted`` of them with a straight move that the cover
    blocks) in :func:`_other_scene` and checks every trajectory on the meshes with the tests' own
    BVH check (:mod:`mesh_check`, 0.005 rad / 1 mm); returns the results."""
    arm = urdf_arm(name)
    scene = _other_scene(arm)
    srdf = URDF_ARMS[name][2]
    meshes = mesh_check.MeshCheck(arm, scene, srdf=ROBOTS / srdf if srdf else None)
    checker = CollisionChecker(arm, scene)
    rng = np.random.default_rng(seed)
    Q = arm.random_configuration(60 * count, rng)
    # goals up to 1.5 rad (or m) per joint from their starts: far random pairs of a long-range arm
    # next to a table are often in parts of the free space that no motion joins
    goals = np.clip(Q + rng.uniform(-1.5, 1.5, Q.shape), arm.lower, arm.upper)
    # the first `blocked_wanted` clear pairs whose straight move the cover blocks, then the first others
    # (pairs are checked in order until both are found: the same picks as checking all of them)
    blocked_pairs, free_pairs = [], []
    for a, b in zip(Q, goals, strict=True):
        if len(blocked_pairs) >= blocked_wanted and len(free_pairs) >= count - blocked_wanted:
            break
        if meshes.clear(a, 1e-3) and meshes.clear(b, 1e-3):
            (free_pairs if checker.spheres.edge_free(a, b, 0.002)[0] else blocked_pairs).append((a, b))
    pick = blocked_pairs[:blocked_wanted]
    pick += free_pairs[: count - len(pick)]
    assert len(pick) == count
    results = []
    for k, (q0, q1) in enumerate(pick):
        r = plan_path(arm, q0, q1, checker, seed=k, time_limit=2.0)
        assert r.status in (PlanStatus.SOLVED, PlanStatus.NO_PATH), r.message
        if r.success:
            hit = meshes.first_hit(r.trajectory)
            assert hit is None, f"{name} query {k}: the trajectory touches the meshes at t = {hit:.4f} s"
            assert meshes.first_hit(r.path) is None
            np.testing.assert_allclose(r.path[0], q0, atol=1e-12)
            np.testing.assert_allclose(r.path[-1], q1, atol=1e-12)
            assert r.report.success and r.total_time >= r.planning_time > 0
        results.append(r)
    return results


@pytest.mark.parametrize("name", ["ur5", "so100"])
def test_urdf_arms_made_elsewhere_plan_motions_that_do_not_touch_their_meshes(name: str) -> None:
    results = _plans_on_meshes(name, 5, 3, 22)
    assert sum(r.success for r in results) >= 4
    assert sum(r.success and r.planner != "straight" for r in results) >= 2


def test_panda_plans_a_query_set() -> None:
    """Panda (its SRDF found beside the URDF): every one of 6 random free queries solved, 4 of them around
    something, every motion clear of the meshes."""
    results = _plans_on_meshes("panda", 6, 4, 23)
    assert all(r.success for r in results), [r.message for r in results if not r.success]
    assert sum(r.planner != "straight" for r in results) >= 3


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ur5", "panda", "so100"])
def test_many_queries_on_urdf_arms_do_not_touch_their_meshes(name: str) -> None:
    results = _plans_on_meshes(name, 16, 10, 31)
    assert sum(r.success for r in results) >= 14
