"""Closed-form IK: contains the generating configuration, every solution exact, batched = single."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arm5_pin import Arm, ArmParams, ParamsError
from arm5_pin.ik import analytic as ika
from arm5_pin.ik import solve_ik
from arm5_pin.ik.analytic import AnalyticIK, roll_of, tool_x_from_roll


@pytest.fixture(scope="module")
def cf(arm: Arm) -> AnalyticIK:
    return AnalyticIK(arm)


@pytest.fixture(scope="module")
def bulk(arm: Arm) -> tuple[np.ndarray, np.ndarray]:
    Q = arm.random_configuration(3000, rng=7)
    return Q, arm.fk(Q)


def test_generating_configuration_is_among_the_solutions(arm: Arm, cf: AnalyticIK, bulk) -> None:
    Q, T = bulk
    for q, Tk in zip(Q, T, strict=True):
        sols = cf.solve_pose(Tk)
        assert 1 <= len(sols) <= 4
        assert np.min(np.abs(sols - q).max(axis=1)) < 1e-7
        assert arm.within_limits(sols, tol=0.0).all()
        for s in sols:  # every solution is exact
            assert np.abs(arm.fk(s) - Tk).max() < 1e-9
        d = np.linalg.norm(sols - 0.5 * (arm.lower + arm.upper), axis=1)
        assert np.all(np.diff(d) >= -1e-12)  # ordered by distance to the reference


def test_batched_equals_single(cf: AnalyticIK, bulk) -> None:
    Q, T = bulk
    qb, valid = cf.solve_pose_batch(T, q0=Q)
    assert np.allclose(qb[:, 0], Q, atol=1e-7)  # nearest to the generating one: itself
    for k in range(0, len(T), 37):
        s = cf.solve_pose(T[k], q0=Q[k])
        assert valid[k].sum() == len(s)
        assert np.allclose(qb[k, : len(s)], s, atol=1e-12)
        assert np.isnan(qb[k, len(s) :]).all()


def test_plain_python_kernel_agrees(cf: AnalyticIK, bulk) -> None:
    Q, T = bulk
    single_py = getattr(ika._single, "py_func", ika._single)  # the source numba compiles
    for k in range(0, 300, 7):
        out = np.empty((4, 5))
        n = single_py(cf._garr, cf.lower, cf.upper, T[k, :3, 3], T[k, :3, 2], T[k, :3, 0], True, Q[k], True, False, out)
        assert np.allclose(out[:n], cf.solve_pose(T[k], q0=Q[k]), atol=1e-12)


@settings(max_examples=80)
@given(st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5))
def test_dls_and_closed_form_agree(arm: Arm, cf: AnalyticIK, frac: list[float]) -> None:
    q = arm.lower + np.asarray(frac) * (arm.upper - arm.lower)
    T = arm.fk(q)
    r = solve_ik(arm, T, closed_form=False, tol_position=1e-10, tol_orientation=1e-10)
    assert r.success
    sols = cf.solve_pose(T)
    assert len(sols) >= 1
    # the DLS answer is one of the closed-form branches, except where the solutions are not
    # isolated (a singular configuration: stretched elbow, position and approach on the base
    # axis), where joint errors grow like sqrt(position error) or a whole family solves
    if arm.singular_values(r.q)[-1] > 1e-2 and np.linalg.norm(T[:2, 3]) > 1e-3:
        assert np.min(np.abs(sols - r.q).max(axis=1)) < 1e-6


def test_axis_mode_uses_reference_roll(arm: Arm, cf: AnalyticIK) -> None:
    q = np.radians([45.0, 80.0, -30.0, 40.0, 120.0])
    T = arm.fk(q)
    sols = cf.solve(T[:3, 3], T[:3, 2], q0=np.radians([0.0, 0.0, 0.0, 0.0, 33.0]))
    assert np.allclose(sols[:, 4], math.radians(33.0))
    for s in sols:
        Ts = arm.fk(s)
        assert np.allclose(Ts[:3, 3], T[:3, 3], atol=1e-9) and np.allclose(Ts[:3, 2], T[:3, 2], atol=1e-9)


def test_axis_error_and_projection(arm: Arm, cf: AnalyticIK) -> None:
    q = np.radians([60.0, 70.0, 20.0, 10.0, 90.0])
    T = arm.fk(q)
    a = T[:3, 2]
    assert cf.axis_error(T[:3, 3], a) < 1e-12
    # turn the approach about the vertical line through the tool: out of the arm's plane
    c, s = math.cos(0.2), math.sin(0.2)
    a2 = np.array([c * a[0] - s * a[1], s * a[0] + c * a[1], a[2]])
    err = cf.axis_error(T[:3, 3], a2)
    assert err > 0.05
    sols = cf.solve(T[:3, 3], a2)
    for sol in sols:  # position still exact, approach the nearest reachable one
        Ts = arm.fk(sol)
        assert np.allclose(Ts[:3, 3], T[:3, 3], atol=1e-9)
        assert math.acos(np.clip(Ts[:3, 2] @ a2, -1, 1)) == pytest.approx(err, abs=1e-9)


def test_out_of_reach_has_no_solution(cf: AnalyticIK) -> None:
    assert cf.solve(np.array([0.5, 0.0, 0.1]), np.array([1.0, 0.0, 0.0])).shape == (0, 5)
    q, valid = cf.solve_batch(np.array([[0.5, 0.0, 0.1]]), np.array([[1.0, 0.0, 0.0]]))
    assert not valid.any() and np.isnan(q).all()


def test_unfiltered_returns_out_of_limit_solutions(arm: Arm, cf: AnalyticIK) -> None:
    q = np.radians([30.0, 60.0, 40.0, -20.0, -30.0])  # q5 below its limit
    T = arm.fk(q)
    assert len(cf.solve_pose(T)) == 0
    raw = cf.solve_pose(T, within_limits=False)
    assert np.min(np.abs(raw - q).max(axis=1)) < 1e-7


def test_roll_helpers_round_trip(arm: Arm) -> None:
    for q in arm.random_configuration(50, rng=3):
        R = arm.fk(q)[:3, :3]
        x = tool_x_from_roll(R[:, 2], roll_of(R))
        assert np.allclose(x, R[:, 0], atol=1e-12)


def _bent(row: int, field: str, old: str, new: str) -> ArmParams:
    from importlib import resources

    toml = resources.files("arm5_pin").joinpath("data/arm5.toml").read_text()
    parts = toml.split("[[joints]]")
    assert len(parts) == 6 and f"{field} = {old}" in parts[row + 1]
    parts[row + 1] = parts[row + 1].replace(f"{field} = {old}", f"{field} = {new}", 1)
    return ArmParams.from_toml("[[joints]]".join(parts))


def test_other_structures_are_refused_with_the_reason() -> None:
    bent = _bent(1, "alpha_deg", "0.0", "10.0")  # the elbow axis is no longer parallel to the shoulder's
    with pytest.raises(ParamsError, match=r"structure: the axes of 'joint2' and 'joint3' should be parallel"):
        AnalyticIK(Arm(bent))


def test_a_turned_tool_and_offsets_are_solved_exactly(rng: np.random.Generator) -> None:
    """alpha5 = 10 deg only turns the tool (a tool transform); d4 and a4 are offsets of the structure."""
    for params in (
        _bent(4, "alpha_deg", "0.0", "10.0"),
        _bent(3, "a_m", "0.0", "0.02"),
        _bent(3, "d_m", "0.0", "0.015"),
        _bent(0, "a_m", "0.0", "-0.03"),
    ):
        arm = Arm(params)
        cf = AnalyticIK(arm)
        assert not cf.identity
        Q = arm.random_configuration(100, rng)
        for q in Q:
            T = arm.fk(q)
            sols = cf.solve_pose(T, q0=q)
            assert len(sols) >= 1 and np.abs(sols[0] - q).max() < 1e-7
            for s in sols:  # every answer is exact and within the limits
                assert np.abs(arm.fk(s) - T).max() < 1e-9
                assert np.all(s >= arm.lower - 1e-12) and np.all(s <= arm.upper + 1e-12)
        qb, valid = cf.solve_pose_batch(arm.fk(Q), q0=Q)
        np.testing.assert_allclose(qb[:, 0], Q, atol=1e-7)
        assert valid[:, 0].all()
