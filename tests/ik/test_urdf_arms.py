"""IK on arms from URDFs made elsewhere (example-robot-data's UR5, Panda, SO-100) and on the
paper's arm re-expressed as a CAD exporter writes it.

Every answer is checked here, by forward kinematics of the arm and against its limits, never
by the solver's own flag alone.
"""

from __future__ import annotations

import importlib.util
import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from arm5_pin import Arm, ArmParams, ParamsError
from arm5_pin.description import ToolSpec
from arm5_pin.ik import IKStatus, closed_form_solver, solve_ik
from arm5_pin.ik.analytic import AnalyticIK, approach_frame
from arm5_pin.ik.path import cartesian_path
from arm5_pin.ik.rate import resolved_rate
from arm5_pin.motion.cartesian import plan_cartesian

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
UR5 = ROBOTS / "ur_description/urdf/ur5_robot.urdf"
PANDA = ROBOTS / "panda_description/urdf/panda.urdf"
SO100 = ROBOTS / "so_arm_description/urdf/so100.urdf"
TOL_P, TOL_O = 1e-6, 1e-6

_spec = importlib.util.spec_from_file_location(
    "structure_tests", Path(__file__).parents[1] / "kinematics" / "test_structure.py"
)
structure_tests = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(structure_tests)


def _arm(key: str) -> Arm:
    if key == "ur5":
        return Arm.from_urdf(UR5, tip="tool0")
    if key == "panda":
        return Arm.from_urdf(PANDA, tip="panda_hand_tcp")  # the fingers are locked (off the chain)
    if key == "so100":
        return Arm.from_urdf(SO100, tip="gripper", locked=["gripper"])
    # SO-100 with the approach along the roll axis (the gripper's -y)
    return Arm(ArmParams.from_urdf(SO100, tip="gripper", locked=["gripper"], tool=ToolSpec(approach_axis=(0, -1, 0))))


@pytest.fixture(scope="module", params=["ur5", "panda", "so100", "so100_roll"])
def any_arm(request: pytest.FixtureRequest) -> Arm:
    return _arm(request.param)


def _rotation_error(R: np.ndarray, R_want: np.ndarray) -> float:
    return float(np.linalg.norm(pin.log3(R.T @ R_want)))


def _check(arm: Arm, q: np.ndarray, target: np.ndarray, mode: str) -> None:
    """The answer q reaches the target in ``mode`` within tolerance and the joint limits."""
    assert np.all(q >= arm.lower) and np.all(q <= arm.upper), q
    T = arm.fk(q)
    assert np.linalg.norm(T[:3, 3] - target[:3, 3]) <= TOL_P
    if mode == "pose":
        assert _rotation_error(T[:3, :3], target[:3, :3]) <= TOL_O
    elif mode == "position+axis":
        a, a_want = T[:3, :3] @ arm.approach_axis, target[:3, :3] @ arm.approach_axis
        assert np.arccos(np.clip(a @ a_want, -1.0, 1.0)) <= TOL_O


def _modes(arm: Arm) -> tuple[str, ...]:
    return ("pose",) if arm.nq >= 6 else ("position", "position+axis", "pose")


def test_the_solver_is_about_the_arms_tool_frame(any_arm: Arm) -> None:
    from arm5_pin.ik.solve import _context

    ctx = _context(any_arm)
    assert ctx.model.frames[ctx.fid].name == any_arm.tool_frame
    if any_arm.approach_axis[2] != 1.0:  # position+axis points the approach frame's z
        axis = ctx.axis_context
        f = axis.model.frames[axis.fid]
        assert f.name == f"{any_arm.tool_frame}_approach"
        q = any_arm.random_configuration(1, rng=0)[0]
        pin.framesForwardKinematics(axis.model, axis.data, q)
        want = any_arm.fk(q)[:3, :3] @ any_arm.approach_axis
        np.testing.assert_allclose(axis.data.oMf[axis.fid].rotation[:, 2], want)


def test_dls_ik_on_fk_targets_succeeds_every_time(any_arm: Arm) -> None:
    arm = any_arm
    Q = arm.random_configuration(60, rng=1)
    T = arm.fk(Q)
    for mode in _modes(arm):
        for k in range(len(Q)):
            target = T[k][:3, 3] if mode == "position" else T[k]
            r = solve_ik(arm, target, mode)
            assert r.success and r.status is IKStatus.CONVERGED, (mode, k, r.message)
            _check(arm, r.q, T[k], mode)
        # the pure DLS answers too (no closed-form seeds)
        for k in range(0, len(Q), 6):
            target = T[k][:3, 3] if mode == "position" else T[k]
            r = solve_ik(arm, target, mode, closed_form=False)
            assert r.success, (mode, k, r.message)
            _check(arm, r.q, T[k], mode)


def test_so100_closed_form_answers_are_exact() -> None:
    arm = _arm("so100")
    cf = closed_form_solver(arm)
    assert cf is not None and not cf.identity and abs(cf.structure.a1) > 0.02
    Q = arm.random_configuration(200, rng=2)
    for q in Q:
        T = arm.fk(q)
        sols = cf.solve_pose(T, q0=q)
        assert len(sols) >= 1 and np.abs(sols[0] - q).max() < 1e-7  # the generating branch comes first
        for s in sols:
            assert np.abs(arm.fk(s) - T).max() < 1e-9
            assert np.all(s >= arm.lower) and np.all(s <= arm.upper)
    qb, valid = cf.solve_pose_batch(arm.fk(Q), q0=Q)
    np.testing.assert_allclose(qb[:, 0], Q, atol=1e-7)
    assert valid[:, 0].all()
    # the gripper's z is perpendicular to the roll axis: a position and that approach have no closed form
    assert not cf.axis_closed_form
    why = r"structure: the tool's approach axis \[0.0, 0.0, 1.0\] is 90 deg off the roll"
    with pytest.raises(ParamsError, match=why):
        cf.solve(T[:3, 3], T[:3, 2])


def test_so100_closed_form_for_an_approach_along_the_roll_axis() -> None:
    arm = _arm("so100_roll")
    cf = AnalyticIK(arm)
    assert cf.axis_closed_form
    for q in arm.random_configuration(200, rng=3):
        T = arm.fk(q)
        a = T[:3, :3] @ arm.approach_axis
        sols = cf.solve(T[:3, 3], a, q0=q)
        assert len(sols) >= 1 and np.abs(sols[0] - q).max() < 1e-7
        for s in sols:
            Ts = arm.fk(s)
            assert np.linalg.norm(Ts[:3, 3] - T[:3, 3]) < 1e-9
            assert np.linalg.norm(Ts[:3, :3] @ arm.approach_axis - a) < 1e-9
        # the approach frame's x sets the roll: the full pose comes back
        x = T[:3, :3] @ approach_frame(arm.approach_axis)[:, 0]
        sols = cf.solve(T[:3, 3], a, x_axis=x, q0=q)
        assert np.abs(arm.fk(sols[0]) - T).max() < 1e-9


@pytest.mark.parametrize(
    ("flip", "rpy_digits", "xyz_digits"), [((), None, None), ((2, 4), None, None), ((1,), 5, 6)], ids=str
)
def test_the_cad_like_paper_arm_gives_the_dh_arms_solutions(
    flip: tuple[int, ...], rpy_digits: int | None, xyz_digits: int | None
) -> None:
    dh_arm = Arm.default()
    cad = Arm.from_urdf(structure_tests.cad_urdf(dh_arm, flip, rpy_digits, xyz_digits))
    signs = np.array([-1.0 if i in flip else 1.0 for i in range(5)])
    cf_dh, cf_cad = AnalyticIK(dh_arm), AnalyticIK(cad)
    assert cf_dh.identity and cf_cad.axis_closed_form
    assert cf_cad.identity == (not flip and rpy_digits is None)  # the exact re-expression is the paper's form
    exact = rpy_digits is None
    tol = 1e-9 if exact else 2e-3  # rounded CAD origins move the tool by ~1e-5 m per joint
    for q in dh_arm.random_configuration(100, rng=4):
        T = dh_arm.fk(q)
        Tc = cad.fk(q * signs)
        want = cf_dh.solve_pose(T, q0=q, within_limits=False)
        got = cf_cad.solve_pose(Tc, q0=q * signs, within_limits=False)
        if exact:
            assert len(got) == len(want)
            np.testing.assert_allclose(got * signs, want, atol=tol)
        else:  # rounded: the branches the rounded chain has exactly, the generating one first
            assert 1 <= len(got) <= len(want)
            np.testing.assert_allclose(got[0], q * signs, atol=1e-7)
            for s in got:
                assert np.abs(cad.fk(s) - Tc).max() < 1e-9
                assert np.abs(want - s * signs).max(axis=1).min() < tol
        want_a = cf_dh.solve(T[:3, 3], T[:3, 2], q0=q, within_limits=False)
        got_a = cf_cad.solve(Tc[:3, 3], Tc[:3, 2], q0=q * signs, within_limits=False)
        if exact:
            np.testing.assert_allclose(got_a * signs, want_a, atol=tol)
        for s in got_a:  # position and approach met on the real chain
            Ts = cad.fk(s)
            assert np.linalg.norm(Ts[:3, 3] - Tc[:3, 3]) < 1e-9
            assert np.linalg.norm(Ts[:3, 2] - Tc[:3, 2]) < 1e-9
        # solve_ik uses the closed form on the CAD arm as on the DH arm; from its own answer it
        # moves nothing, from another start it answers by the closed form (exact re-expressions)
        for mode in ("pose", "position+axis", "position"):
            r = solve_ik(cad, Tc[:3, 3] if mode == "position" else Tc, mode, q0=q * signs)
            assert r.success, r.message
            _check(cad, r.q, Tc, mode)
            assert r.iterations == 0 and r.message == "q0 meets the target"
            if exact and mode == "pose":
                r = solve_ik(cad, Tc, mode)
                assert r.success and r.iterations == 0 and "closed form" in r.message
                _check(cad, r.q, Tc, mode)


@pytest.mark.parametrize("key", ["ur5", "panda", "so100"])
def test_cartesian_lines_and_resolved_rate(key: str) -> None:
    arm = _arm(key)
    rng = np.random.default_rng(5)
    mode = "pose" if arm.nq >= 6 else "position"
    done = 0
    for _ in range(20):
        q0 = arm.random_configuration(1, rng)[0]
        q1 = np.clip(q0 + rng.uniform(-0.15, 0.15, arm.nq), arm.lower, arm.upper)
        T0, T1 = arm.fk(q0), arm.fk(q1)
        s = np.linspace(0.0, 1.0, 15)
        res = cartesian_path(arm, T0, T1, s, mode=mode, q0=q0)
        if not res.success:  # a line between two reachable poses may leave the workspace: judged below
            continue
        done += 1
        for k, q in enumerate(res.q):
            _check(arm, q, res.poses[k], mode)
        motion = plan_cartesian(arm, T0, T1, mode=mode, q0=q0, rate_hz=50.0)
        assert motion.success, motion.summary()
        for k, q in enumerate(motion.path.q):
            _check(arm, q, motion.path.poses[k], mode)
        # resolved rate along the line: the tool moves along it
        v = (T1[:3, 3] - T0[:3, 3]) / 1.0
        w = pin.log3(T0[:3, :3].T @ T1[:3, :3])
        w = T0[:3, :3] @ w
        rr = resolved_rate(arm, q0, v, w if mode == "pose" else None, mode)
        if not rr.damped:
            want = np.concatenate((v, w)) * rr.scale
            np.testing.assert_allclose(rr.twist[:3], want[:3], atol=1e-9)
            if mode == "pose":
                np.testing.assert_allclose(rr.twist[3:], want[3:], atol=1e-9)
        if done >= 4:
            break
    assert done >= 4


def test_resolved_rate_turns_the_approach_axis_of_the_tool_as_asked() -> None:
    """A twist the arm can make (J qd): position+axis meets its linear part and its angular part
    across the tool's approach axis (the gripper's -y on the SO-100), not the spin about it."""
    arm = _arm("so100_roll")
    rng = np.random.default_rng(6)
    checked = 0
    for q in arm.random_configuration(10, rng):
        twist = arm.jacobian(q) @ rng.uniform(-0.2, 0.2, arm.nq)
        rr = resolved_rate(arm, q, twist[:3], twist[3:], "position+axis")
        if rr.damped:  # near a singularity the rates are damped on purpose
            continue
        checked += 1
        assert rr.scale == 1.0 and rr.task_error < 1e-9
        a = arm.fk(q)[:3, :3] @ arm.approach_axis
        np.testing.assert_allclose(rr.twist[:3], twist[:3], atol=1e-9)
        np.testing.assert_allclose(np.cross(rr.twist[3:], a), np.cross(twist[3:], a), atol=1e-9)
    assert checked >= 5


def test_chains_without_the_structure_have_no_closed_form_and_say_why() -> None:
    from arm5_pin.ik import IKInputError

    ur5 = _arm("ur5")
    with pytest.raises(ParamsError, match=r"structure: the paper's structure has 5 joints, this arm has 6"):
        AnalyticIK(ur5)
    assert closed_form_solver(ur5) is None
    why = r"closed_form: no closed form for this arm: .*ur5_robot.urdf: structure: .* has 6"
    with pytest.raises(IKInputError, match=why):
        solve_ik(ur5, ur5.fk(ur5.neutral()), closed_form=True)
    # a 5-joint chain (Panda joints 2 to 6) whose second and third axes are not parallel
    panda5 = Arm.from_urdf(PANDA, tip="panda_link8", locked=["panda_joint1", "panda_joint7"])
    why = r"structure: the axes of 'panda_joint3' and 'panda_joint4' should be parallel"
    with pytest.raises(ParamsError, match=why):
        AnalyticIK(panda5)
