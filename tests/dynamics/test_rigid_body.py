"""Gravity, RNEA, mass matrix, forward dynamics and static torque, cross-validated.

Against the test's own Newton-Euler from the DH table (reference.py), finite differences of the
potential energy, M qdd + h = tau, and on UR5 (its URDF's inertials) against raw Pinocchio and the
same identities.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from arm5_pin import Arm, ConfigurationError, ParamsError

_spec = importlib.util.spec_from_file_location("dyn_conftest", Path(__file__).with_name("conftest.py"))
_c = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_c)
reference, inertials_of, UR5 = _c.reference, _c.inertials_of, _c.UR5

DH_KEYS = ["paper", "paper_inertial", "random6"]


def _states(arm: Arm, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return arm.random_configuration(n, rng), rng.uniform(-2, 2, (n, arm.nq)), rng.uniform(-5, 5, (n, arm.nq))


@pytest.mark.parametrize("key", DH_KEYS)
def test_inverse_dynamics_matches_newton_euler_from_the_dh_table(dh_arms, key) -> None:
    arm = dh_arms[key]
    dh, inert = arm.params.dh_table, inertials_of(arm.params)
    payload = _c.dh_with_offset_payload(arm)
    Q, V, A = _states(arm, 20, 1)
    tau = arm.inverse_dynamics(Q, V, A)
    ref = np.array(
        [reference.newton_euler(dh, inert, q, v, a, payload=payload) for q, v, a in zip(Q, V, A, strict=True)]
    )
    np.testing.assert_allclose(tau, ref, rtol=1e-9, atol=1e-10)
    g = arm.gravity_torque(Q)
    ref_g = np.array([reference.newton_euler(dh, inert, q, 0 * q, 0 * q, payload=payload) for q in Q])
    np.testing.assert_allclose(g, ref_g, rtol=1e-9, atol=1e-12)
    for k in range(3):  # the one-configuration path too
        np.testing.assert_allclose(arm.gravity_torque(Q[k]), ref_g[k], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(arm.inverse_dynamics(Q[k], V[k], A[k]), ref[k], rtol=1e-9, atol=1e-10)


@pytest.mark.parametrize("key", ["paper", "random6"])
def test_gravity_is_the_gradient_of_the_potential_energy(dh_arms, key) -> None:
    arm = dh_arms[key]
    dh, inert = arm.params.dh_table, inertials_of(arm.params)
    h = 1e-6
    for q in arm.random_configuration(10, 5):
        fd = np.array(
            [
                (reference.potential_energy(dh, inert, q + h * e) - reference.potential_energy(dh, inert, q - h * e))
                / (2 * h)
                for e in np.eye(arm.nq)
            ]
        )
        np.testing.assert_allclose(arm.gravity_torque(q), fd, atol=1e-8)


@pytest.mark.parametrize("key", DH_KEYS)
def test_mass_matrix_and_forward_dynamics_agree_with_rnea(dh_arms, key) -> None:
    arm = dh_arms[key]
    Q, V, A = _states(arm, 15, 2)
    M = arm.mass_matrix(Q)
    h = arm.nonlinear_effects(Q, V)
    tau = arm.inverse_dynamics(Q, V, A)
    np.testing.assert_allclose(np.einsum("kij,kj->ki", M, A) + h, tau, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(M, np.swapaxes(M, 1, 2), atol=1e-14)
    assert (np.linalg.eigvalsh(M) > 0).all()
    np.testing.assert_allclose(arm.forward_dynamics(Q, V, tau), A, rtol=1e-8, atol=1e-8)
    # M's columns are RNEA without velocity and gravity: tau(e_j) - g
    dh, inert = arm.params.dh_table, inertials_of(arm.params)
    payload = _c.dh_with_offset_payload(arm)
    for j in range(arm.nq):
        e = np.eye(arm.nq)[j]
        col = reference.newton_euler(dh, inert, Q[0], 0 * e, e, gravity=False, payload=payload)
        np.testing.assert_allclose(M[0][:, j], col, rtol=1e-9, atol=1e-12)


def test_batched_shapes_and_broadcasting(dh_arms) -> None:
    arm = dh_arms["paper"]
    Q = arm.random_configuration(6, 3).reshape(2, 3, arm.nq)
    assert arm.gravity_torque(Q).shape == (2, 3, arm.nq)
    assert arm.mass_matrix(Q).shape == (2, 3, arm.nq, arm.nq)
    zero = np.zeros(arm.nq)
    np.testing.assert_allclose(arm.inverse_dynamics(Q, zero, zero), arm.gravity_torque(Q), atol=1e-12)
    np.testing.assert_allclose(arm.forward_dynamics(Q, zero, arm.gravity_torque(Q)), 0.0, atol=1e-9)
    np.testing.assert_allclose(arm.mass_matrix(Q)[1, 2], arm.mass_matrix(Q[1, 2]), atol=1e-15)
    with pytest.raises(ConfigurationError, match="qd"):
        arm.inverse_dynamics(Q, np.zeros((4, arm.nq)), zero)
    with pytest.raises(ConfigurationError, match="q"):
        arm.gravity_torque(np.array([np.nan] * arm.nq))
    with pytest.raises(ConfigurationError, match="q"):
        arm.gravity_torque(np.zeros(arm.nq + 1))
    q, nan, inf = arm.neutral(), np.full(arm.nq, np.nan), np.full(arm.nq, np.inf)
    with pytest.raises(ConfigurationError, match="qd"):
        arm.inverse_dynamics(q, nan, zero)
    with pytest.raises(ConfigurationError, match="qdd"):
        arm.inverse_dynamics(q, zero, inf)
    with pytest.raises(ConfigurationError, match="tau"):
        arm.forward_dynamics(q, zero, nan)
    with pytest.raises(ConfigurationError, match="q"):
        arm.mass_matrix(inf)
    with pytest.raises(ConfigurationError, match="q"):
        arm.gravity_torque(np.array([True] * arm.nq))
    np.testing.assert_allclose(arm.gravity_torque([0.0] * arm.nq), arm.gravity_torque(np.zeros(arm.nq)))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_one_non_finite_entry_anywhere_is_refused_by_every_quantity(bad: float) -> None:
    """One vector of floats takes the short way to Pinocchio; a NaN or infinity in any entry of any
    input still ends in the typed error naming the input (M does not depend on the first joint's
    value, so only a check of the input catches it there)."""
    arm = Arm.default()
    zero = np.zeros(arm.nq)
    arm.gravity_torque(zero)  # the short way is set up
    cases = [  # (quantity, number of inputs, the bad one's place, its name)
        (arm.gravity_torque, 1, 0, "q"),
        (arm.mass_matrix, 1, 0, "q"),
        (arm.inverse_dynamics, 3, 0, "q"),
        (arm.inverse_dynamics, 3, 1, "qd"),
        (arm.inverse_dynamics, 3, 2, "qdd"),
        (arm.forward_dynamics, 3, 0, "q"),
        (arm.forward_dynamics, 3, 1, "qd"),
        (arm.forward_dynamics, 3, 2, "tau"),
    ]
    for i in range(arm.nq):
        x = zero.copy()
        x[i] = bad
        for f, k, place, field in cases:
            args = [zero] * k
            args[place] = x
            with pytest.raises(ConfigurationError) as e:
                f(*args)
            assert e.value.field == field, (f.__name__, i, field)


def test_one_configuration_results_are_new_arrays_and_follow_the_payload() -> None:
    arm = Arm.default()
    rng = np.random.default_rng(5)
    q, v, a = arm.random_configuration(rng=rng), rng.normal(size=arm.nq), rng.normal(size=arm.nq)
    outs = [arm.gravity_torque(q), arm.inverse_dynamics(q, v, a), arm.mass_matrix(q), arm.forward_dynamics(q, v, a)]
    kept = [o.copy() for o in outs]
    arm.gravity_torque(q + 1.0), arm.inverse_dynamics(q + 1.0, a, v), arm.mass_matrix(q + 1.0)
    arm.forward_dynamics(q + 1.0, a, v)
    for o, k in zip(outs, kept, strict=True):
        np.testing.assert_array_equal(o, k)  # not overwritten by the next call
    # the same numbers as one row of a batch (the batched way)
    np.testing.assert_allclose(outs[0], arm.gravity_torque(q[None])[0], atol=1e-12)
    np.testing.assert_allclose(outs[1], arm.inverse_dynamics(q[None], v, a)[0], atol=1e-12)
    np.testing.assert_allclose(outs[2], arm.mass_matrix(q[None])[0], atol=1e-12)
    np.testing.assert_allclose(outs[3], arm.forward_dynamics(q[None], v, a)[0], atol=1e-9)
    # float32, integers, a list and a strided view give the float64 answer
    np.testing.assert_allclose(
        arm.gravity_torque(q.astype(np.float32)), arm.gravity_torque(q.astype(np.float32).astype(float)), atol=1e-12
    )
    np.testing.assert_allclose(arm.mass_matrix(np.zeros(arm.nq, dtype=int)), arm.mass_matrix(np.zeros(arm.nq)))
    np.testing.assert_allclose(arm.inverse_dynamics(list(q), v, a), outs[1], atol=1e-12)
    wide = np.repeat(q, 2)[::2]
    np.testing.assert_allclose(arm.forward_dynamics(wide, v, a), outs[3], atol=1e-12)
    # finite entries whose sum overflows are still computed (the full check decides)
    huge = np.array([1e308, 1e308] + [0.0] * (arm.nq - 2))
    np.testing.assert_allclose(
        arm.gravity_torque(huge), pin.computeGeneralizedGravity(arm.model, arm.data, huge), atol=1e-9
    )
    # the payload changes what the short way computes
    arm.set_payload(0.3)
    g3 = arm.gravity_torque(q)
    np.testing.assert_allclose(g3, arm.gravity_torque(q[None])[0], atol=1e-12)
    assert np.abs(g3 - outs[0]).max() > 1e-3
    arm.set_payload(0.0)
    np.testing.assert_allclose(arm.gravity_torque(q), outs[0], atol=1e-15)


def test_payload_is_the_static_torque_of_its_weight(dh_arms) -> None:
    arm = Arm.default()
    Q = arm.random_configuration(8, 4)
    g0 = arm.gravity_torque(Q)
    arm.set_payload(0.2)
    assert arm.payload[0] == 0.2
    g1 = arm.gravity_torque(Q)
    weight = np.array([0.0, 0.0, 0.2 * 9.81, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(g1 - g0, arm.static_torque(Q, weight), atol=1e-12)
    # the design note's numbers: the arm held straight out, 100 g at tool0
    q = np.radians([90.0, 0.0, 0.0, 0.0, 90.0])
    arm.set_payload(0.1)
    assert arm.gravity_torque(q)[1] == pytest.approx(1.0332, abs=1e-4)
    arm.set_payload(0.0)
    assert arm.gravity_torque(q)[1] == pytest.approx(0.8321, abs=1e-4)
    with pytest.raises(ParamsError, match="payload_kg"):
        arm.set_payload(-0.1)
    with pytest.raises(ParamsError, match="payload_kg"):
        arm.set_payload(float("nan"))
    with pytest.raises(ParamsError, match="payload_com_m"):
        arm.set_payload(0.1, (0.0, 0.0))
    with pytest.raises(ParamsError, match="payload_com_m"):
        arm.set_payload(0.1, ("a", "b", "c"))


def test_static_torque_is_virtual_work(dh_arms) -> None:
    arm = dh_arms["random6"]
    rng = np.random.default_rng(9)
    for q in arm.random_configuration(5, 9):
        w = rng.normal(size=6)
        tau = arm.static_torque(q, w)
        dq = rng.normal(size=arm.nq) * 1e-7
        T0, T1 = arm.fk(q), arm.fk(q + dq)
        dp = T1[:3, 3] - T0[:3, 3]
        dR = T1[:3, :3] @ T0[:3, :3].T
        dtheta = 0.5 * np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]])
        assert tau @ dq == pytest.approx(w[:3] @ dp + w[3:] @ dtheta, rel=1e-5, abs=1e-14)
    with pytest.raises(ConfigurationError, match="wrench"):
        arm.static_torque(arm.neutral(), np.zeros(5))


def test_ur5_uses_its_urdf_inertials() -> None:
    arm = Arm.from_urdf(UR5, tip="tool0")
    raw = pin.buildModelFromUrdf(str(UR5))
    data = raw.createData()
    Q, V, A = _states(arm, 10, 3)
    for q, v, a in zip(Q, V, A, strict=True):
        np.testing.assert_allclose(arm.inverse_dynamics(q, v, a), pin.rnea(raw, data, q, v, a), atol=1e-10)
    np.testing.assert_allclose(
        arm.gravity_torque(Q), [pin.computeGeneralizedGravity(raw, data, q) for q in Q], atol=1e-10
    )
    M = arm.mass_matrix(Q)
    np.testing.assert_allclose(
        np.einsum("kij,kj->ki", M, A) + arm.nonlinear_effects(Q, V), arm.inverse_dynamics(Q, V, A), atol=1e-9
    )
    # the potential energy of the URDF's links, by finite differences
    q = Q[0]

    def V_of(x: np.ndarray) -> float:
        poses = arm.frame_poses(x, arm._chain_links)
        total = 0.0
        for j, link in enumerate(arm._chain_links, start=1):
            Y = arm.model.inertias[j]
            c = poses[link][:3, :3] @ Y.lever + poses[link][:3, 3]
            total += -Y.mass * np.array([0, 0, -9.81]) @ c
        return total

    fd = [(V_of(q + 1e-6 * e) - V_of(q - 1e-6 * e)) / 2e-6 for e in np.eye(6)]
    np.testing.assert_allclose(arm.gravity_torque(q), fd, atol=1e-7)


def test_the_kernel_matches_pinocchio_on_many_configurations(dh_arms) -> None:
    for arm in (*dh_arms.values(), Arm.from_urdf(UR5, tip="tool0")):
        Q = arm.random_configuration(500, 11)
        ref = [pin.computeGeneralizedGravity(arm.model, arm.data, q) for q in Q] if arm.payload[0] == 0 else None
        if ref is not None:
            np.testing.assert_allclose(arm.gravity_torque(Q), ref, atol=1e-12)
        np.testing.assert_allclose(arm.gravity_torque(Q), [arm.gravity_torque(q) for q in Q], atol=1e-12)
