"""Point-to-point profiles: boundary conditions, continuity, analytic peaks, the paper's claim."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arm5_pin.trajectory import (
    CubicProfile,
    PiecewisePolynomial,
    QuinticProfile,
    SCurveProfile,
    TrapezoidProfile,
    scurve_shape,
)

Q0 = np.radians([10.0, 30.0, 0.0, 20.0, 90.0])
QF = np.radians([120.0, 90.0, -45.0, 60.0, 90.0])
D = QF - Q0


def one_sided(traj: PiecewisePolynomial, t: np.ndarray):
    return traj.sample_one_sided(t, "left"), traj.sample_one_sided(t, "right")


def check_derivatives(traj: PiecewisePolynomial, rtol: float = 1e-5) -> None:
    """qd, qdd, qddd agree with central differences of q, qd, qdd away from the breakpoints."""
    tb = traj.breakpoints()
    mids = 0.5 * (tb[:-1] + tb[1:])
    h = 1e-6 * traj.duration
    for t in mids:
        a, b = traj.sample(t - h), traj.sample(t + h)
        c = traj.sample(t)
        for lo, hi, d in ((a.q, b.q, c.qd), (a.qd, b.qd, c.qdd), (a.qdd, b.qdd, c.qddd)):
            fd = (hi - lo) / (2 * h)
            assert np.allclose(fd, d, rtol=rtol, atol=1e-6 * (1 + np.abs(d).max()))


# -- cubic ------------------------------------------------------------------------------------


def test_cubic_rest_to_rest_is_the_papers_eqs_32_to_34():
    T = 2.5
    p = CubicProfile(Q0, QF, T)
    t = np.linspace(0.0, T, 101)
    s = p.sample(t)
    tt = t[:, None]
    q = Q0 + 3 * D / T**2 * tt**2 - 2 * D / T**3 * tt**3  # Eq. 32
    qd = 6 * D / T**2 * tt - 6 * D / T**3 * tt**2  # Eq. 33
    qdd = 6 * D / T**2 - 12 * D / T**3 * tt  # Eq. 34
    assert np.abs(s.q - q).max() < 1e-12
    assert np.abs(s.qd - qd).max() < 1e-12
    assert np.abs(s.qdd - qdd).max() < 1e-12
    # the coefficients of Eqs. 28-31
    c = p.coeffs[:, 0, :]
    assert np.allclose(c[:, 0], Q0, atol=0, rtol=0)
    assert np.abs(c[:, 1]).max() == 0.0
    assert np.abs(c[:, 2] - 3 * D / T**2).max() < 1e-15
    assert np.abs(c[:, 3] + 2 * D / T**3).max() < 1e-15


def test_cubic_boundary_conditions_with_velocities(rng):
    for _ in range(20):
        q0, qf = rng.uniform(-3, 3, 5), rng.uniform(-3, 3, 5)
        v0, vf = rng.uniform(-2, 2, 5), rng.uniform(-2, 2, 5)
        T = rng.uniform(0.1, 5.0)
        p = CubicProfile(q0, qf, T, v0, vf)
        s = p.sample(np.array([0.0, T]))
        assert np.abs(s.q[0] - q0).max() < 1e-12 and np.abs(s.q[1] - qf).max() < 1e-12
        assert np.abs(s.qd[0] - v0).max() < 1e-12 and np.abs(s.qd[1] - vf).max() < 1e-12
        check_derivatives(p)


def test_cubic_acceleration_jumps_the_papers_claim():
    """The cubic's acceleration jumps from 0 to 6 (qf - q0)/tf^2 at the start and back at the end."""
    T = 2.0
    m = CubicProfile(Q0, QF, T).metrics()
    expected = 6 * D / T**2
    assert np.abs(m.start_acceleration_jump - expected).max() < 1e-12
    assert np.abs(m.end_acceleration_jump - expected).max() < 1e-12
    assert np.abs(m.max_acceleration_jump - np.abs(expected)).max() < 1e-12
    assert {j.t for j in m.acceleration_jumps} == {0.0, T}
    assert len(m.acceleration_jumps) == 2 * np.count_nonzero(D)  # joint 5 does not move


def test_quintic_has_no_acceleration_jump():
    T = 2.0
    m = QuinticProfile(Q0, QF, T).metrics()
    assert np.abs(m.start_acceleration_jump).max() < 1e-12
    assert np.abs(m.end_acceleration_jump).max() < 1e-12
    assert m.max_acceleration_jump.max() == 0.0
    assert m.acceleration_jumps == []


def test_cubic_analytic_peaks():
    T = 1.7
    p = CubicProfile(Q0, QF, T)
    m = p.metrics()
    assert np.abs(m.peak_velocity - 1.5 * np.abs(D) / T).max() < 1e-12  # at t = T/2
    assert np.abs(m.peak_acceleration - 6 * np.abs(D) / T**2).max() < 1e-12  # at t = 0, T
    assert np.abs(m.peak_jerk - 12 * np.abs(D) / T**3).max() < 1e-12  # constant
    assert np.abs(p.sample(T / 2).qd - 1.5 * D / T).max() < 1e-12


def test_quintic_analytic_peaks():
    T = 1.7
    p = QuinticProfile(Q0, QF, T)
    s = p.sample(np.array([T / 2, T * (0.5 - math.sqrt(3) / 6), 0.0]))
    assert np.abs(s.qd[0] - 15 / 8 * D / T).max() < 1e-12
    assert np.abs(s.qdd[1] - 10 / math.sqrt(3) * D / T**2).max() < 1e-12
    assert np.abs(s.qddd[2] - 60 * D / T**3).max() < 1e-12
    m = p.metrics()
    assert np.allclose(m.peak_velocity, 15 / 8 * np.abs(D) / T, rtol=1e-12)
    assert np.allclose(m.peak_acceleration, 10 / math.sqrt(3) * np.abs(D) / T**2, rtol=1e-5)
    assert np.allclose(m.peak_jerk, 60 * np.abs(D) / T**3, rtol=1e-12)


def test_quintic_boundary_conditions(rng):
    for _ in range(20):
        q0, qf = rng.uniform(-3, 3, 5), rng.uniform(-3, 3, 5)
        v0, vf, a0, af = (rng.uniform(-2, 2, 5) for _ in range(4))
        T = rng.uniform(0.1, 5.0)
        p = QuinticProfile(q0, qf, T, v0, vf, a0, af)
        s = p.sample(np.array([0.0, T]))
        pairs = ((s.q[0], q0), (s.q[1], qf), (s.qd[0], v0), (s.qd[1], vf), (s.qdd[0], a0), (s.qdd[1], af))
        for got, want in pairs:
            assert np.abs(got - want).max() < 1e-12 * max(1.0, 1 / T**2)
        check_derivatives(p)


def test_continuity_orders():
    T = 1.3
    t = np.linspace(0.0, T, 41)[1:-1]
    # cubic: C1 inside and the acceleration is continuous inside (one polynomial), jumps only at the ends
    for prof, order in ((CubicProfile(Q0, QF, T), 1), (QuinticProfile(Q0, QF, T), 2)):
        left, right = one_sided(prof, t)
        assert np.abs(left.q - right.q).max() < 1e-12
        assert np.abs(left.qd - right.qd).max() < 1e-12
        m = prof.metrics()
        if order == 1:
            assert m.max_acceleration_jump.max() > 1.0
        else:
            assert m.max_acceleration_jump.max() == 0.0


# -- trapezoid and S-curve ----------------------------------------------------------------------


def test_trapezoid_from_duration():
    T = 2.0
    p = TrapezoidProfile(Q0, QF, T)  # Ta = T/3: same peak speed as the cubic
    m = p.metrics()
    assert np.abs(m.peak_velocity - 1.5 * np.abs(D) / T).max() < 1e-12
    assert np.abs(m.peak_acceleration - 1.5 * np.abs(D) / T / (T / 3)).max() < 1e-12
    s = p.sample(np.array([0.0, T]))
    assert np.abs(s.q[0] - Q0).max() < 1e-12 and np.abs(s.q[1] - QF).max() < 1e-12
    assert np.abs(s.qd).max() < 1e-12
    # C1: position and velocity continuous at the switching times, acceleration jumps there
    tb = p.breakpoints()
    left, right = one_sided(p, tb)
    assert np.abs(left.q - right.q).max() < 1e-12 and np.abs(left.qd - right.qd).max() < 1e-12
    jump_times = sorted({round(j.t, 12) for j in m.acceleration_jumps})
    assert jump_times == pytest.approx([0.0, T / 3, 2 * T / 3, T])
    check_derivatives(p)


def test_trapezoid_triangular_and_cruise_cases():
    p = TrapezoidProfile.from_limits([0.0, 0.0], [0.1, 5.0], [2.0, 2.0], [4.0, 4.0])
    # joint 1 alone: triangle, 2 sqrt(D/a); joint 2: cruise, D/v + v/a
    assert p.duration == pytest.approx(5.0 / 2.0 + 2.0 / 4.0, rel=1e-15)
    single = TrapezoidProfile.from_limits([0.0], [0.1], 2.0, 4.0)
    assert single.duration == pytest.approx(2 * math.sqrt(0.1 / 4.0), rel=1e-15)
    assert single.t_cruise[0] == 0.0


@pytest.mark.parametrize(("D", "case"), [(5.0, "cruise"), (0.6, "a reached"), (0.01, "neither")])
def test_scurve_shape_cases(D, case):
    v, a, j = 2.0, 4.0, 40.0
    Tj, Ta, Tv, vp, A, J = scurve_shape(D, v, a, j)
    assert 2 * Tj <= Ta + 1e-15
    if case == "cruise":
        assert Tv > 0 and vp == pytest.approx(v) and A == pytest.approx(a)
    elif case == "a reached":
        assert Tv == 0 and vp < v and A == pytest.approx(a) and Ta > 2 * Tj
    else:
        assert Tv == 0 and A < a and Ta == pytest.approx(2 * Tj)
    p = SCurveProfile.from_limits([0.0], [D], v, a, j)
    s = p.sample(np.array([0.0, p.duration]))
    assert abs(s.q[1, 0] - D) < 1e-12 and abs(s.qd[1, 0]) < 1e-12 and abs(s.qdd[1, 0]) < 1e-12
    m = p.metrics()
    assert m.peak_velocity[0] == pytest.approx(vp, rel=1e-12)
    assert m.peak_acceleration[0] == pytest.approx(A, rel=1e-12)
    assert m.peak_jerk[0] == pytest.approx(J, rel=1e-12)


def test_scurve_is_c2_with_bounded_jerk():
    v, a, j = np.full(5, 3.0), np.full(5, 10.0), np.full(5, 60.0)
    p = SCurveProfile.from_limits(Q0, QF, v, a, j)
    tb = p.breakpoints()
    left, right = one_sided(p, tb)
    for f in ("q", "qd", "qdd"):
        assert np.abs(getattr(left, f) - getattr(right, f)).max() < 1e-12
    m = p.metrics()
    assert m.max_acceleration_jump.max() == 0.0
    assert m.start_acceleration_jump.max() == 0.0 and np.abs(m.end_acceleration_jump).max() < 1e-12
    assert (m.peak_jerk <= j * (1 + 1e-12)).all()
    s = p.sample(np.linspace(0, p.duration, 5001))
    assert np.isfinite(s.qddd).all() and (np.abs(s.qddd) <= j * (1 + 1e-12)).all()
    check_derivatives(p)


def test_scurve_from_duration():
    T = 1.5
    p = SCurveProfile(Q0, QF, T, accel_fraction=0.3, jerk_fraction=0.25)
    s = p.sample(np.array([0.0, T]))
    assert np.abs(s.q[1] - QF).max() < 1e-12 and np.abs(s.qd).max() < 1e-12 and np.abs(s.qdd).max() < 1e-12
    Ta, Tj = 0.3 * T, 0.25 * 0.3 * T
    m = p.metrics()
    vp = np.abs(D) / (T - Ta)
    assert np.allclose(m.peak_velocity, vp, rtol=1e-12)
    assert np.allclose(m.peak_acceleration, vp / (Ta - Tj), rtol=1e-12)
    assert np.allclose(m.peak_jerk[D != 0], (vp / (Ta - Tj) / Tj)[D != 0], rtol=1e-12)


@settings(max_examples=40)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["trapezoid", "scurve"]))
def test_limits_never_exceeded_and_boundaries(seed, kind):
    rng = np.random.default_rng(seed)
    q0, qf = rng.uniform(-2, 2, 5), rng.uniform(-2, 2, 5)
    v, a = rng.uniform(0.2, 6.0, 5), rng.uniform(0.5, 30.0, 5)
    j = a * rng.uniform(1.0, 50.0, 5)
    if kind == "trapezoid":
        p = TrapezoidProfile.from_limits(q0, qf, v, a)
    else:
        p = SCurveProfile.from_limits(q0, qf, v, a, j)
    t = np.linspace(0.0, p.duration, 2001)
    s = p.sample(t)
    tol = 1 + 1e-9
    assert (np.abs(s.qd) <= v * tol).all() and (np.abs(s.qdd) <= a * tol).all()
    if kind == "scurve":
        assert (np.abs(s.qddd) <= j * tol).all()
    assert np.abs(s.q[0] - q0).max() < 1e-12 and np.abs(s.q[-1] - qf).max() < 1e-12
    assert np.abs(s.qd[[0, -1]]).max() < 1e-12
    assert p.metrics().within(v, a, j if kind == "scurve" else None)
