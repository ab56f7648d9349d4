"""Regression tests of the IK defects found by trying the package as a new user (issue 15)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from arm5_pin import Arm
from arm5_pin.ik import closed_form_solver, solve_ik


def test_position_mode_returns_q0_behind_the_base_axis(arm: Arm) -> None:
    """#3: a q0 that solves the target is the answer, also with the tool behind the base axis."""
    q0 = np.array([0.21914134, 2.27517005, 0.94679014, -0.74412953, 0.29631682])
    r = solve_ik(arm, arm.fk(q0)[:3, 3], mode="position", q0=q0)
    assert r.success
    np.testing.assert_allclose(r.q, q0, atol=1e-9)
    Q = arm.random_configuration(400, rng=11)
    for q in Q:
        r = solve_ik(arm, arm.fk(q)[:3, 3], mode="position", q0=q)
        assert r.success and np.abs(r.q - q).max() < 1e-6, (q, r.q)


def _on_axis_targets(arm: Arm, count: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """(q, T): the tool exactly on the base axis with a vertical approach (a family of solutions)."""
    g = closed_form_solver(arm).geometry
    rng = np.random.default_rng(3)
    out = []
    while len(out) < count:
        t2 = rng.uniform(0.2, 3.0)
        c23 = -g.a2 * np.cos(t2) / g.a3  # wrist on the axis: a2 c2 + a3 c23 = 0
        if abs(c23) > 1.0:
            continue
        t23 = np.arccos(c23) * rng.choice([1.0, -1.0])
        t3 = (t23 - t2 + np.pi) % (2 * np.pi) - np.pi
        t4 = ((0.0 if rng.random() < 0.5 else np.pi) - t23 + np.pi) % (2 * np.pi) - np.pi
        q = np.array([rng.uniform(0.0, np.pi), t2, t3, t4, rng.uniform(0.0, np.pi)])
        if np.any(q < arm.lower) or np.any(q > arm.upper):
            continue
        T = arm.fk(q)
        T[:2, 3] = 0.0  # exactly on the axis, approach exactly vertical
        x = T[:3, 0].copy()
        x[2] = 0.0
        x /= np.linalg.norm(x)
        T[:3, 0], T[:3, 2] = x, (0.0, 0.0, np.sign(T[2, 2]))
        T[:3, 1] = np.cross(T[:3, 2], x)
        out.append((q, T))
    return out


def test_vertical_approach_on_the_base_axis(arm: Arm) -> None:
    """#5: the yaw is free there; the closed form picks one whose roll is within joint 5's range."""
    cf = closed_form_solver(arm)
    for k, (_, T) in enumerate(_on_axis_targets(arm, 600)):
        sols = cf.solve_pose(T)
        assert len(sols), T
        q0 = arm.random_configuration(1, rng=k)[0]
        r = solve_ik(arm, T, mode="pose", q0=q0)
        assert r.success, r.message
        Tq = arm.fk(r.q)
        assert np.linalg.norm(Tq[:3, 3] - T[:3, 3]) < 1e-6
        assert np.linalg.norm(pin.log3(T[:3, :3] @ Tq[:3, :3].T)) < 1e-6


def test_solution_between_two_limits_from_the_default_seed(arm: Arm) -> None:
    """#5: a position whose only solutions lie within 1e-6 rad of two joint limits is found."""
    q = np.array([0.10180567732618266, 3.324293914690569e-07, -1.5707957569069977, -0.24855057715397422, 0.6])
    r = solve_ik(arm, arm.fk(q)[:3, 3], mode="position")
    assert r.success, r.message
    assert np.linalg.norm(arm.fk(r.q)[:3, 3] - arm.fk(q)[:3, 3]) < 1e-6


def test_closed_form_near_the_base_axis_is_exact(arm: Arm) -> None:
    """#6: a tool 1e-12 .. 1e-10 m from the base axis: the plane comes from the approach, not noise."""
    cf = closed_form_solver(arm)
    g = cf.geometry
    rng = np.random.default_rng(0)
    checked = 0
    while checked < 200:
        t3, t4 = rng.uniform(-1.4, 1.4, 2)
        delta = 10.0 ** rng.uniform(-12, -10)
        t2 = rng.uniform(0.3, 2.8)
        for _ in range(60):  # Newton: horizontal reach of the tool = delta
            f = g.d5 * np.sin(t2 + t3 + t4) + g.a3 * np.cos(t2 + t3) + g.a2 * np.cos(t2) - delta
            df = g.d5 * np.cos(t2 + t3 + t4) - g.a3 * np.sin(t2 + t3) - g.a2 * np.sin(t2)
            t2 -= f / df
        q = np.array([rng.uniform(0.1, 3.0), t2, t3, t4, rng.uniform(0.1, 3.0)])
        if np.any(q < arm.lower) or np.any(q > arm.upper):
            continue
        T = arm.fk(q)
        if not 1e-13 < np.hypot(*T[:2, 3]) < 2e-10 or np.hypot(*T[:2, 2]) < 1e-3:
            continue
        checked += 1
        assert cf.axis_error(T[:3, 3], T[:3, 2]) == 0.0
        sols = cf.solve_pose(T, q0=q)
        assert len(sols)
        Ts = arm.fk(sols[0])
        assert np.linalg.norm(pin.log3(T[:3, :3] @ Ts[:3, :3].T)) < 1e-12
        assert np.linalg.norm(Ts[:3, 3] - T[:3, 3]) < 1e-9
