"""IK without false failures on CAD-exported arms and on any other chain (issue 20, items 1-6).

Targets are made by forward kinematics of configurations within the limits, so each one is
reachable; every answer is judged here by the arm's own forward kinematics and limits
(``cad_arms.reaches``), never by the solver's flag alone. Where a target is not reachable, the
status must agree with what is measured: ``joint_limits`` names the joints (by the arm's own
names) that an answer outside the limits needs, ``unreachable`` is never said of a target that an
answer within the tolerances meets, ``orientation_unreachable`` only with the position met.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from arm5_pin import Arm
from arm5_pin.ik import IKStatus, closed_form_solver, solve_ik
from arm5_pin.ik.analytic import AnalyticIK

_spec = importlib.util.spec_from_file_location("cad_arms", Path(__file__).with_name("cad_arms.py"))
cad_arms = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cad_arms)
make, modes, reaches, target_of, errors = (
    cad_arms.make,
    cad_arms.modes,
    cad_arms.reaches,
    cad_arms.target_of,
    cad_arms.errors,
)

_ARMS: dict[str, Arm] = {}


def arm_of(key: str) -> Arm:
    if key not in _ARMS:
        _ARMS[key] = make(key)
    return _ARMS[key]


def _solve_all(arm: Arm, n: int, seed: int, **kwargs: object) -> list[str]:
    """Solve ``n`` FK-made targets in every mode; the failures as readable lines."""
    Q = arm.random_configuration(n, rng=seed)
    T = arm.fk(Q)
    bad = []
    for mode in modes(arm):
        for k in range(n):
            r = solve_ik(arm, target_of(T[k], mode), mode, **kwargs)
            if not (r.success and reaches(arm, r.q, T[k], mode)):
                bad.append(f"{mode} #{k}: {r.status.value}: {r.message}")
    return bad


def test_the_so101_fixture_is_a_cad_export_with_the_papers_structure() -> None:
    """The fixture has what makes CAD arms hard: axes parallel to ~1e-5 only, a lateral offset,
    the tool point 8 mm off the roll axis and its z across it."""
    arm = arm_of("so101")
    assert arm.joint_names == ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll"]
    cf = closed_form_solver(arm)
    s = cf.structure
    assert 1e-6 < s.deviation < 1e-4 and s.residual_position > 1e-6  # the closed form alone is not exact
    assert abs(math.hypot(*s.tool[:2, 3]) - 0.0079) < 1e-4
    assert not cf.axis_closed_form
    cad = arm_of("paper_cad")
    assert closed_form_solver(cad).structure.deviation > 1e-7 and cad.tool_frame == "gripper_tip"
    assert "gripper" not in cad.joint_names  # the jaw is off the chain


@pytest.mark.parametrize("key", ["so101", "so101_roll", "paper_cad", "paper_cad_on_axis", "so100", "so100_roll"])
def test_fk_targets_on_cad_arms_never_fail(key: str) -> None:
    """#1, #2: every FK-made target is solved in every mode (the SO-101 failed in pose and
    position+axis mode, the CAD-like paper arm in more than half of its position+axis targets)."""
    assert _solve_all(arm_of(key), 250, seed=1) == []


@pytest.mark.parametrize("key", ["paper", "ur5", "panda", "dh3", "dh4", "dh6", "dh7"])
def test_fk_targets_on_other_arms_never_fail(key: str) -> None:
    assert _solve_all(arm_of(key), 250, seed=1) == []


@pytest.mark.parametrize("key", ["dh3r1", "dh4r2", "dh5r3", "dh6r4", "dh7r5", "dh5r6"])
def test_fk_targets_on_random_dh_arms_never_fail(key: str) -> None:
    """Random twists and lengths, limits +-160 deg: the runs that stall at a limit are not the end."""
    assert _solve_all(arm_of(key), 150, seed=1) == []


@pytest.mark.slow
@pytest.mark.parametrize("key", cad_arms.PAPER_LIKE + cad_arms.OTHERS)
def test_a_thousand_fk_targets_per_mode_never_fail(key: str) -> None:
    """The issue's goal as stated: 0 failures on 1,000 FK-made targets in every mode."""
    assert _solve_all(arm_of(key), 1000, seed=2) == []


def _stretched(arm: Arm, rng: np.random.Generator) -> np.ndarray:
    """A configuration with the elbow straight (canonical theta3 = 0), within the limits."""
    s = closed_form_solver(arm).structure
    while True:
        th = s.to_theta(arm.random_configuration(1, rng=rng)[0])
        th[2] = 0.0
        q = s.to_q(th)
        if np.all(q >= arm.lower) and np.all(q <= arm.upper):
            return q


@pytest.mark.parametrize("key", ["paper", "so101", "paper_cad"])
def test_a_stretched_target_just_past_the_reach_is_solved(key: str) -> None:
    """#1: 1e-7 m beyond a stretched pose is within the tolerance: the stretched answer meets it
    (it came back ``unreachable`` with an answer 2-3 cm off)."""
    arm = arm_of(key)
    rng = np.random.default_rng(5)
    for _ in range(25):
        q = _stretched(arm, rng)
        T = arm.fk(q)
        shoulder = arm.frame_pose(q, arm.link_frames[2])[:3, 3]
        wrist = arm.frame_pose(q, arm.link_frames[4])[:3, 3]
        T[:3, 3] += 1e-7 * (wrist - shoulder) / np.linalg.norm(wrist - shoulder)
        for mode in modes(arm):
            r = solve_ik(arm, target_of(T, mode), mode)
            assert r.success, (mode, r.status.value, r.message)
            pe, oe = errors(arm, r.q, T, mode)
            assert pe <= 1e-6 and oe <= 1e-6


def _out_of_plane_but_valid(arm: Arm, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, float]:
    """A pose 1.3 .. 6.3 urad out of the arm's plane for which a configuration exists within 1e-6 m
    and 1e-6 rad: q's own pose, moved 0.9e-6 m sideways and turned 0.9e-6 rad about the vertical,
    both so as to add up out of the plane. Returns (q, target, out-of-plane angle rad)."""
    cf = closed_form_solver(arm)
    while True:
        q = arm.random_configuration(1, rng=rng)[0]
        T = arm.fk(q)
        side = np.cross([0.0, 0.0, 1.0], T[:3, 3])
        if np.linalg.norm(side) < 0.05:
            continue
        side /= np.linalg.norm(side)
        out = T.copy()
        out[:3, 3] += 0.9e-6 * side
        out[:3, :3] = pin.exp3(np.array([0.0, 0.0, -0.9e-6])) @ T[:3, :3]
        err = cf.axis_error_pose(out[:3, 3], out[:3, :3])
        if 1.3e-6 <= err <= 6.3e-6:
            return q, out, err


def test_poses_a_few_microradians_out_of_the_plane_are_accepted_when_an_answer_meets_them() -> None:
    """#5: the closed form measured 1.3 .. 6.3 urad out of the plane and said
    ``orientation_unreachable``; but the answer may use the position tolerance too."""
    arm = arm_of("paper")
    rng = np.random.default_rng(8)
    for _ in range(40):
        q, T, err = _out_of_plane_but_valid(arm, rng)
        assert reaches(arm, q, T, "pose")  # a valid answer exists by construction
        r = solve_ik(arm, T, "pose")
        assert r.success, (err, r.message)
        assert reaches(arm, r.q, T, "pose")


def test_max_iterations_is_said_when_the_budget_ends_the_search() -> None:
    """#2: a reachable target given too few iterations is ``max_iterations``, not
    ``orientation_unreachable`` (which the measured errors do not show)."""
    arm = arm_of("so101_roll")
    Q = arm.random_configuration(20, rng=3)
    for q in Q:
        r = solve_ik(arm, arm.fk(q), "position+axis", max_iterations=2, max_restarts=0, closed_form=False)
        if r.success:
            continue
        assert r.status is IKStatus.MAX_ITERATIONS, r.message


def _beyond_roll_limit(arm: Arm, rng: np.random.Generator) -> np.ndarray:
    """A pose that needs the roll 0.4 rad past its upper limit (the rest within its limits)."""
    while True:
        q = arm.random_configuration(1, rng=rng)[0]
        q[4] = arm.upper[4] + 0.4
        T = arm.fk(q)
        other = q.copy()
        other[4] -= 2.0 * math.pi  # the same pose, unless that is within the limits
        if other[4] < arm.lower[4]:
            sols = closed_form_solver(arm).solve_pose(T)
            if len(sols) == 0:
                return T


@pytest.mark.parametrize("key", ["so101", "paper"])
def test_joint_limits_names_the_joints_by_the_arms_names(key: str) -> None:
    """#1, #6: ``joint_limits`` says which joint and by how much, in the arm's own words
    (``wrist_roll``, not ``joint5``), never with an empty list."""
    arm = arm_of(key)
    rng = np.random.default_rng(4)
    for _ in range(10):
        T = _beyond_roll_limit(arm, rng)
        r = solve_ik(arm, T, "pose")
        assert not r.success
        if r.status is IKStatus.JOINT_LIMITS:
            named = [name for name in arm.joint_names if f"{name} by " in r.message]
            assert named, r.message  # at least one joint, by its own name and with the excess
            assert "exceeds ;" not in r.message and not r.message.startswith("exceeds")
        else:  # another branch may exist within the limits but for the orientation
            assert r.status is IKStatus.ORIENTATION_UNREACHABLE, r.message
        if key != "paper":
            assert "joint5" not in r.message and "joint1" not in r.message


def test_statuses_agree_with_the_measured_errors() -> None:
    """#1: on perturbed targets, each status is backed by what the answer measures."""
    rng = np.random.default_rng(9)
    for key in ("so101", "paper_cad", "ur5"):
        arm = arm_of(key)
        for q in arm.random_configuration(40, rng=rng):
            T = arm.fk(q)
            T[:3, :3] = pin.exp3(rng.normal(size=3) * 0.05) @ T[:3, :3]  # an orientation turned off
            T[:3, 3] += rng.normal(size=3) * 0.01
            for mode in modes(arm)[1:]:
                r = solve_ik(arm, target_of(T, mode), mode)
                pe, oe = errors(arm, r.q, T, mode)
                assert np.all(r.q >= arm.lower) and np.all(r.q <= arm.upper)
                assert pe == pytest.approx(r.position_error, abs=1e-12)
                if r.success:
                    assert pe <= 1e-6 and oe <= 1e-6
                elif r.status is IKStatus.ORIENTATION_UNREACHABLE:
                    # the position alone can be met within the limits: show it
                    p = solve_ik(arm, T[:3, 3], "position", q0=r.q)
                    assert p.success, (key, mode, r.message)
                elif r.status is IKStatus.JOINT_LIMITS:
                    assert any(name in r.message for name in arm.joint_names), r.message
                else:
                    assert r.status in (IKStatus.UNREACHABLE, IKStatus.MAX_ITERATIONS), r.message


# ------------------------------------------------------------------------------------------
# The closed form on CAD arms (#3)
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("key", ["so101", "so101_roll", "paper_cad", "paper_cad_on_axis"])
def test_every_closed_form_branch_is_exact_on_the_real_chain(key: str) -> None:
    """#3: each branch reaches the pose to 1e-9 (it was up to 300x worse than the structure's
    residual), the generating configuration is among them, and no branch the chain has is missing."""
    arm = arm_of(key)
    cf = AnalyticIK(arm)
    Q = arm.random_configuration(300, rng=6)
    for q in Q:
        T = arm.fk(q)
        sols = cf.solve_pose(T, q0=q)
        assert len(sols) >= 1, q
        assert np.abs(sols[0] - q).max() < 1e-7  # the generating branch, nearest to itself
        for s in sols:
            Ts = arm.fk(s)
            assert np.linalg.norm(Ts[:3, 3] - T[:3, 3]) < 1e-9
            assert np.linalg.norm(pin.log3(T[:3, :3] @ Ts[:3, :3].T)) < 1e-9
            assert np.all(s >= arm.lower) and np.all(s <= arm.upper)
        qb, valid = cf.solve_pose_batch(T, q0=q)
        np.testing.assert_allclose(qb[valid], sols, atol=1e-12)


@pytest.mark.parametrize("key", ["so101", "paper_cad"])
def test_the_closed_form_misses_no_branch(key: str) -> None:
    """#3: every answer that damped least squares finds from many seeds is one of the branches."""
    arm = arm_of(key)
    cf = AnalyticIK(arm)
    rng = np.random.default_rng(7)
    for q in arm.random_configuration(12, rng=rng):
        T = arm.fk(q)
        sols = cf.solve_pose(T, q0=q)
        for seed in arm.random_configuration(25, rng=rng):
            r = solve_ik(
                arm, T, "pose", q0=seed, closed_form=False, max_restarts=0, tol_position=1e-10, tol_orientation=1e-10
            )
            if r.success and arm.singular_values(r.q)[-1] > 1e-2:
                assert np.abs(sols - r.q).max(axis=1).min() < 1e-6, (r.q, sols)


def test_path_reports_name_the_arms_joints() -> None:
    """#6: a jump or a speed violation along a path is told with the arm's joint names."""
    from arm5_pin.ik import solve_path

    arm = arm_of("so101")
    qa = arm.random_configuration(1, rng=2)[0]
    qb = qa.copy()
    qb[0] += 0.8 if qb[0] < 0.0 else -0.8
    res = solve_path(arm, arm.fk(np.stack([qa, qb])), "pose", q0=qa, times=[0.0, 0.01])
    text = res.summary()
    assert "jump at sample 1: shoulder_pan by" in text and "shoulder_pan needs" in text, text
    assert "joint1" not in text


def test_the_closed_form_knows_whether_it_is_exact() -> None:
    """docs/ik.md: the paper's arm and the SO-100 are their canonical form, CAD exports are not."""
    assert closed_form_solver(arm_of("paper")).exact and closed_form_solver(arm_of("so100")).exact
    assert not closed_form_solver(arm_of("so101")).exact and not closed_form_solver(arm_of("paper_cad")).exact


@pytest.mark.parametrize("key", ["so101", "so101_roll", "so100", "paper_cad"])
def test_seeds_start_near_the_answer_of_a_position_and_approach(key: str) -> None:
    """The seam: for a position and approach on a tool off the roll axis (no closed form), the
    roll search gives a start next to the configuration that made the target (a few mrad off on
    a CAD arm whose approach is the roll axis: the tool's 8 mm offset alone turns the plane)."""
    from arm5_pin.ik.targets import parse_task

    arm = arm_of(key)
    cf = closed_form_solver(arm)
    near = close = 0
    Q = arm.random_configuration(100, rng=12)
    for q in Q:
        task = parse_task("position+axis", arm.fk(q), approach_frame=cf._Ra)
        S, inside = cf.seeds(task, q)
        assert S.shape[1] == 5 and inside.shape == (len(S),)
        assert not inside[np.argmax(~inside) :].any() or inside.all()  # within the limits first
        d = np.abs(S - q).max(axis=1).min() if len(S) else np.inf
        near += d < 2e-2
        close += d < 1e-3
    assert near >= 95 and close >= 75
