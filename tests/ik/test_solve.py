"""Damped-least-squares IK: success on FK-made targets, limits, statuses, bad input."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arm5_pin import Arm, ArmParams, ConfigurationError
from arm5_pin.ik import IKInputError, IKStatus, closed_form_solver, solve_ik

N_BULK = 3000


def _rot_err(R1: np.ndarray, R2: np.ndarray) -> float:
    return float(np.linalg.norm(pin.log3(R1 @ R2.T)))


def _check(arm: Arm, r, T: np.ndarray, mode: str, tol: float = 1e-6) -> None:
    """Independent check of an answer (never the solver's own flag)."""
    assert r.success, r.message
    assert r.status is IKStatus.CONVERGED
    assert arm.within_limits(r.q, tol=0.0), np.degrees(r.q)
    Tq = arm.fk(r.q)
    assert np.linalg.norm(Tq[:3, 3] - T[:3, 3]) <= tol
    if mode == "pose":
        assert _rot_err(Tq[:3, :3], T[:3, :3]) <= tol
    elif mode == "position+axis":
        c = float(np.clip(Tq[:3, 2] @ T[:3, 2], -1.0, 1.0))
        assert math.acos(c) <= tol * 1.01 + 1e-8  # acos loses digits near 1


@pytest.fixture(scope="module")
def bulk(arm: Arm) -> tuple[np.ndarray, np.ndarray]:
    Q = arm.random_configuration(N_BULK, rng=20261214)
    return Q, arm.fk(Q)


@pytest.mark.parametrize("mode", ["pose", "position+axis", "position"])
def test_every_fk_target_is_solved_with_closed_form_seed(arm: Arm, bulk, mode: str) -> None:
    Q, T = bulk
    for Tk in T:
        r = solve_ik(arm, Tk[:3, 3] if mode == "position" else Tk, mode=mode)
        _check(arm, r, Tk, mode)


@pytest.mark.parametrize("mode", ["pose", "position+axis", "position"])
def test_every_fk_target_is_solved_by_dls_alone(arm: Arm, bulk, mode: str) -> None:
    """No closed form: pure damped least squares from the generic seed, with restarts."""
    Q, T = bulk
    for Tk in T[:2000]:
        r = solve_ik(arm, Tk[:3, 3] if mode == "position" else Tk, mode=mode, closed_form=False)
        _check(arm, r, Tk, mode)


@settings(max_examples=60)
@given(
    st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5),
    st.sampled_from(["pose", "position+axis", "position"]),
    st.booleans(),
)
def test_hypothesis_targets(arm: Arm, frac: list[float], mode: str, cf: bool) -> None:
    q = arm.lower + np.asarray(frac) * (arm.upper - arm.lower)
    T = arm.fk(q)
    r = solve_ik(arm, T[:3, 3] if mode == "position" else T, mode=mode, closed_form=None if cf else False)
    _check(arm, r, T, mode)


def test_se3_target_and_user_tolerance(arm: Arm) -> None:
    q = np.radians([30.0, 60.0, 40.0, -20.0, 90.0])
    M = pin.SE3(arm.fk(q))
    r = solve_ik(arm, M, closed_form=False, tol_position=1e-3, tol_orientation=1e-3)
    assert r.success
    assert r.position_error <= 1e-3 and r.orientation_error <= 1e-3


def test_deterministic(arm: Arm) -> None:
    T = arm.fk(np.radians([10.0, 150.0, -80.0, 70.0, 5.0]))
    a = solve_ik(arm, T, closed_form=False, seed=3)
    b = solve_ik(arm, T, closed_form=False, seed=3)
    assert np.array_equal(a.q, b.q) and a.iterations == b.iterations


def test_prefers_solution_near_q0(arm: Arm) -> None:
    q = np.radians([40.0, 70.0, 50.0, -30.0, 45.0])
    T = arm.fk(q)
    sols = closed_form_solver(arm).solve_pose(T)
    assert len(sols) >= 2
    for s in sols:
        r = solve_ik(arm, T, q0=s + 0.01)
        assert np.allclose(r.q, s, atol=1e-9)


def test_outside_reach_returns_quickly(arm: Arm) -> None:
    import time

    solve_ik(arm, [0.1, 0.1, 0.1], mode="position", closed_form=False)  # loads the compiled kernels
    for p in ([1.0, 0.0, 0.1], [0.0, -0.5, 0.3], [0.0, 0.0, 0.5]):
        t = time.perf_counter()
        r = solve_ik(arm, p, mode="position")
        assert time.perf_counter() - t < 0.1
        assert not r.success and r.status is IKStatus.UNREACHABLE
        assert "beyond the arm's reach" in r.message
        assert arm.within_limits(r.q)
        # the returned configuration reaches towards the target
        assert r.position_error == pytest.approx(np.linalg.norm(np.subtract(p, [0, 0, 0.105])) - 0.355, abs=1e-3)


def test_just_outside_and_on_the_boundary(arm: Arm) -> None:
    # stretched straight up: q2 = 90, elbow and wrist straight: on the reach sphere
    q = np.radians([90.0, 90.0, 0.0, 90.0, 90.0])
    T = arm.fk(q)
    assert np.linalg.norm(T[:3, 3] - [0, 0, 0.105]) == pytest.approx(0.355)
    for mode in ("position", "position+axis", "pose"):
        r = solve_ik(arm, T[:3, 3] if mode == "position" else T, mode=mode)
        _check(arm, r, T, mode)
    p_out = T[:3, 3] + [0.0, 0.0, 1e-4]
    r = solve_ik(arm, p_out, mode="position")
    assert r.status is IKStatus.UNREACHABLE and not r.success
    assert r.position_error == pytest.approx(1e-4, abs=1e-7)


def test_singular_q0_target(arm: Arm) -> None:
    """q = 0 (rank 4) as the target: solved in every mode, with or without the closed form."""
    T = arm.fk(np.zeros(5))
    for mode in ("position", "position+axis", "pose"):
        for cf in (None, False):
            r = solve_ik(arm, T[:3, 3] if mode == "position" else T, mode=mode, closed_form=cf)
            _check(arm, r, T, mode)


def test_orientation_out_of_reach_is_reported(arm: Arm) -> None:
    q = np.radians([30.0, 60.0, 40.0, -20.0, 90.0])
    T = arm.fk(q)
    T2 = T.copy()
    T2[:3, :3] = pin.utils.rotate("z", math.radians(20.0)) @ T[:3, :3]  # approach leaves the plane
    for mode in ("pose", "position+axis"):
        r = solve_ik(arm, T2, mode=mode)
        assert not r.success and r.status is IKStatus.ORIENTATION_UNREACHABLE
        assert r.axis_error == pytest.approx(math.radians(20.0) * math.sin(math.radians(90.0)), abs=0.05)
        assert "out of the vertical plane" in r.message and "deg" in r.message
        assert arm.within_limits(r.q)
        # the weighted least-squares compromise is better than the exact-position projection
        cost = r.position_error**2 + (0.1 * r.orientation_error) ** 2
        assert cost < (0.1 * r.axis_error) ** 2


def test_orientation_unreachable_generic_geometry() -> None:
    """A DH table without the closed form: the DLS alone says the orientation is out of reach."""
    params = ArmParams.default()
    data = {"arm": {"name": "bent"}, "joints": []}
    for j in params.joints:
        data["joints"].append(
            {
                "name": j.name,
                "a_m": j.dh.a,
                "alpha_deg": math.degrees(j.dh.alpha),
                "d_m": j.dh.d,
                "lower_deg": math.degrees(j.limits.lower),
                "upper_deg": math.degrees(j.limits.upper),
                "velocity_rad_s": 6.0,
                "servo": {
                    "pin": j.servo.pin,
                    "angle_deg": list(map(math.degrees, (j.limits.lower, j.limits.upper))),
                    "pulse_us": [500.0, 2500.0],
                },
            }
        )
    data["joints"][1]["alpha_deg"] = 5.0  # not the paper's structure (the elbow axis is tilted)
    arm = Arm(ArmParams.from_dict(data))
    assert closed_form_solver(arm) is None
    q = np.radians([30.0, 60.0, 40.0, -20.0, 90.0])
    T = arm.fk(q)
    r = solve_ik(arm, T)
    _check(arm, r, T, "pose")
    T2 = T.copy()
    T2[:3, :3] = pin.utils.rotate("z", math.radians(20.0)) @ T[:3, :3]
    r = solve_ik(arm, T2, max_restarts=3)
    assert r.status is IKStatus.ORIENTATION_UNREACHABLE and not r.success
    with pytest.raises(IKInputError, match="closed_form"):
        solve_ik(arm, T, closed_form=True)


def test_roll_outside_joint_limits(arm: Arm) -> None:
    q = np.radians([30.0, 60.0, 40.0, -20.0, -30.0])  # q5 = -30 deg is below its limit of 0
    T = arm.fk(q)
    r = solve_ik(arm, T)
    assert not r.success and r.status is IKStatus.JOINT_LIMITS
    assert "joint5 by 30 deg" in r.message
    assert arm.within_limits(r.q)


def test_position_axis_with_roll(arm: Arm) -> None:
    from arm5_pin.ik.analytic import roll_of

    q = np.radians([30.0, 60.0, 40.0, -20.0, 70.0])
    T = arm.fk(q)
    roll = roll_of(T[:3, :3])
    r = solve_ik(arm, T[:3, 3], mode="position+axis", approach=T[:3, 2], roll=roll)
    _check(arm, r, T, "pose")
    r2 = solve_ik(arm, T[:3, 3], mode="position+axis", approach=T[:3, 2])
    _check(arm, r2, T, "position+axis")


@pytest.mark.parametrize("target", [[np.nan, 0.0, 0.1], [0.1, np.inf, 0.1]])
def test_non_finite_position(arm: Arm, target) -> None:
    with pytest.raises(IKInputError, match="target"):
        solve_ik(arm, target, mode="position")


def test_bad_inputs(arm: Arm) -> None:
    T = arm.fk(np.radians([30.0, 60.0, 40.0, -20.0, 90.0]))
    bad = T.copy()
    bad[0, 0] = np.nan
    with pytest.raises(IKInputError, match="target"):
        solve_ik(arm, bad)
    skew = T.copy()
    skew[:3, :3] *= 1.1
    with pytest.raises(IKInputError, match="target: rotation"):
        solve_ik(arm, skew)
    with pytest.raises(IKInputError, match="approach: must be a unit"):
        solve_ik(arm, T[:3, 3], mode="position+axis", approach=[0.0, 0.0, 2.0])
    with pytest.raises(IKInputError, match="approach: is the zero"):
        solve_ik(arm, T[:3, 3], mode="position+axis", approach=[0.0, 0.0, 0.0])
    with pytest.raises(IKInputError, match="approach"):
        solve_ik(arm, T[:3, 3], mode="position+axis")
    with pytest.raises(ConfigurationError, match="q0"):
        solve_ik(arm, T, q0=[0.0, 0.0, 0.0])
    with pytest.raises(IKInputError, match="mode"):
        solve_ik(arm, T, mode="6d")
    with pytest.raises(IKInputError, match="tol_position"):
        solve_ik(arm, T, tol_position=-1.0)
    with pytest.raises(IKInputError, match="target"):
        solve_ik(arm, np.eye(3))
    with pytest.raises(ValueError, match="roll"):
        solve_ik(arm, T, mode="pose", roll=0.3)


def test_log3_kernel_matches_pinocchio() -> None:
    """The kernel's log3/Jlog3 (compiled code cannot call Pinocchio) are Pinocchio's maps."""
    from arm5_pin.ik import _kernel as ikmod

    rng = np.random.default_rng(1)
    w, J = np.empty(3), np.empty((3, 3))
    for k in range(600):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        th = [rng.uniform(0.0, np.pi), 1e-7, np.pi - 1e-6, np.pi - 1e-3, 1e-4, 0.0][k % 6]
        R = pin.exp3(th * axis)
        ikmod.log3_jlog3(R, w, J)
        assert np.allclose(w, pin.log3(R), atol=1e-6)
        if th < np.pi - 1e-3:
            assert np.allclose(J, pin.Jlog3(R), atol=1e-5)


def test_projected_step_matches_numpy() -> None:
    """The projected LM step (compiled, and its plain-Python source) against numpy's solve."""
    from arm5_pin.ik import _kernel as ikmod

    step_py = getattr(ikmod.lm_step, "py_func", ikmod.lm_step)

    rng = np.random.default_rng(4)
    lo, hi = np.zeros(5), np.ones(5)
    for _ in range(200):
        J = rng.normal(size=(6, 5))
        e = rng.normal(size=6)
        lam = 10.0 ** rng.uniform(-6, 0)
        q = rng.uniform(0.2, 0.8, size=5)
        out_py, out_c = np.empty(5), np.empty(5)
        step_py(J, e, lam, q, lo, hi, out_py)
        ikmod.lm_step(J, e, lam, q, lo, hi, out_c)
        ref = np.clip(q + np.linalg.solve(J.T @ J + lam * np.eye(5), J.T @ e), lo, hi)
        assert np.allclose(out_py, ref, atol=1e-9) and np.allclose(out_c, ref, atol=1e-9)
        # a joint at its lower limit that the step pushes down is frozen; the others re-solved
        q[0] = 0.0
        step_py(J, e, lam, q, lo, hi, out_py)
        ikmod.lm_step(J, e, lam, q, lo, hi, out_c)
        assert np.allclose(out_py, out_c, atol=1e-9)
        dq = np.linalg.solve(J.T @ J + lam * np.eye(5), J.T @ e)
        if dq[0] < 0.0:
            assert out_py[0] == 0.0
            sub = np.linalg.solve((J.T @ J)[1:, 1:] + lam * np.eye(4), (J.T @ e)[1:])
            blocked_again = (q[1:] <= 1e-12) & (sub < 0)
            if not blocked_again.any():
                assert np.allclose(out_py[1:], np.clip(q[1:] + sub, 0.0, 1.0), atol=1e-9)


def test_position_mode_leaves_the_roll_alone(arm: Arm, bulk) -> None:
    """Nothing moves that was not asked for: in position mode the roll stays at q0's."""
    Q, T = bulk
    q0 = np.radians([80.0, 100.0, 30.0, -20.0, 33.0])
    for Tk in T[:300]:
        for cf in (None, False):
            r = solve_ik(arm, Tk[:3, 3], mode="position", q0=q0, closed_form=cf)
            assert r.success and abs(r.q[4] - q0[4]) < 1e-12
