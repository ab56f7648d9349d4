"""Rigid-body dynamics of an arm on Pinocchio: gravity, inverse and forward dynamics, mass matrix, static torque.

The inertials are the arm's own: a DH description's ``[joints.inertial]`` (else the generated
URDF's estimate), a URDF's ``<inertial>`` elements. A payload (``[tool] payload_kg``,
``payload_com_m``, or :func:`set_payload`) is a point mass at the tool frame, added to the link
that carries the tool. Gravity is Pinocchio's ``model.gravity``, (0, 0, -9.81) m/s^2 in the base
frame.

Every quantity takes one configuration ``(n,)`` or a batch ``(..., n)`` (inputs broadcast against
each other) and is also a method of :class:`~arm5_pin.kinematics.model.Arm` (``arm.gravity_torque(q)``
and so on, added when :mod:`arm5_pin.dynamics` is imported, which ``import arm5_pin`` does):

* :func:`gravity_torque` g(q): the joint torques (N m; N for a prismatic joint) that hold the arm
  still against gravity; the batched form runs a compiled kernel (numba) on serial chains;
* :func:`inverse_dynamics` tau = M(q) qdd + C(q, qd) qd + g(q) (Pinocchio's RNEA);
* :func:`mass_matrix` M(q) (CRBA, symmetric);
* :func:`forward_dynamics` qdd = M^-1 (tau - C qd - g) (ABA);
* :func:`nonlinear_effects` h(q, qd) = C(q, qd) qd + g(q);
* :func:`static_torque` tau = J(q)^T w: the joint torques that make the tool exert the wrench
  ``w = (f, m)`` (N, N m) on its surroundings, ``f`` and ``m`` in the base frame's axes with the
  moment about the tool frame's origin (the frame of the paper's Jacobian, Pinocchio's
  ``LOCAL_WORLD_ALIGNED``); gravity not included (add :func:`gravity_torque`).

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> arm = Arm.default()
    >>> q = np.radians([90.0, 0.0, 0.0, 0.0, 90.0])       # held straight out
    >>> round(float(arm.gravity_torque(q)[1]), 3)          # shoulder, N m
    0.832
    >>> arm.set_payload(0.1)                               # 100 g at the tool
    >>> round(float(arm.gravity_torque(q)[1]), 3)
    1.033
    >>> arm.set_payload(0.0)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..description.inertial import check_inertia
from ..exceptions import ConfigurationError, ParamsError
from ._kernels import _finite_vector_py, _finite_vectors_py, compiled_checks, gravity_batch

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import Arm

_ATTR = "_arm5_dynamics"
# the input checks of the one-configuration calls: plain Python until the first arm's dynamics are
# built, then compiled (numba loads them from its cache then, not when the package is imported)
finite_vector, finite_vectors = _finite_vector_py, _finite_vectors_py
_BOUND = "_arm5_model_data"  # (model, data) of the arm's dynamics, for the one-configuration calls
_rnea = pin.rnea
_gravity = pin.computeGeneralizedGravity
_crba = pin.crba
_aba = pin.aba
_nle = pin.nonLinearEffects


class ArmDynamics:
    """The dynamic model of one arm: a copy of its Pinocchio model with the payload, and the kernel's arrays.

    One per arm (``dynamics_of(arm)``), rebuilt by :func:`set_payload`. Not thread-safe (one
    ``pinocchio.Data``), as :class:`~arm5_pin.kinematics.model.Arm` is not.

    Attributes:
        model: The Pinocchio model with the payload on the tool's link.
        data: Its data.
        payload_mass: The payload (kg).
        payload_com: Its centre of mass in the tool frame (m).
    """

    def __init__(self, arm: Arm, payload_mass: float, payload_com: Sequence[float]) -> None:
        model = pin.Model(arm.model)
        _check_inertias(arm, model)
        self.payload_mass = float(payload_mass)
        self.payload_com = np.array(payload_com, dtype=float)
        if self.payload_mass > 0.0:
            frame = model.frames[arm.frame_id(arm.tool_frame)]
            lever = frame.placement.act(self.payload_com)
            point = pin.Inertia(self.payload_mass, lever, np.zeros((3, 3)))
            model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + point
        self.model = model
        self.data = model.createData()
        self.nq = model.nq
        self.kernel = _chain_arrays(model)

    def gravity_batch(self, flat: np.ndarray) -> np.ndarray:
        """g(q) for ``(N, n)`` configurations (N m)."""
        out = np.empty_like(flat)
        if self.kernel is not None:
            gravity_batch(flat, *self.kernel, out)
        else:
            for k, qk in enumerate(flat):
                out[k] = _gravity(self.model, self.data, qk)
        return out


def _check_inertias(arm: Arm, model: pin.Model) -> None:
    """Every link's mass finite and >= 0, every inertia a possible one (the link is named)."""
    links = ["(base)", *arm._chain_links]
    for j in range(1, model.njoints):
        Y = model.inertias[j]
        name = links[j] if j < len(links) else model.names[j]
        field = f"{name}.inertial"
        if not np.isfinite(Y.mass) or Y.mass < 0.0:
            raise ParamsError(f"{field}.mass", f"must be a finite mass >= 0 kg, got {Y.mass!r}", arm.params.source)
        if not np.isfinite(Y.lever).all():
            raise ParamsError(f"{field}.com", f"must be finite, got {Y.lever.tolist()}", arm.params.source)
        I = np.asarray(Y.inertia)
        if Y.mass == 0.0 and not I.any():
            continue
        if np.linalg.eigvalsh(0.5 * (I + I.T))[0] <= -1e-12 * max(float(np.abs(I).max()), 1e-300):
            check_inertia(I, Y.mass, f"{field}.inertia", arm.params.source)


def _chain_arrays(model: pin.Model) -> tuple[np.ndarray, ...] | None:
    """The kernel's arrays of a serial chain of 1-DOF revolute and prismatic joints (else ``None``)."""
    n = model.njoints - 1
    if model.nq != n or model.nv != n or list(model.parents) != [0, *range(n)]:
        return None
    R0, p0, axis = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    prismatic, mass, lever = np.zeros(n, dtype=np.bool_), np.empty(n), np.empty((n, 3))
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    for j in range(1, model.njoints):
        S = np.asarray(data.joints[j].S).reshape(6, -1)
        if S.shape[1] != 1:
            return None
        lin, ang = S[:3, 0], S[3:, 0]
        if np.allclose(lin, 0.0) and abs(np.linalg.norm(ang) - 1.0) < 1e-12:
            axis[j - 1] = ang
        elif np.allclose(ang, 0.0) and abs(np.linalg.norm(lin) - 1.0) < 1e-12:
            axis[j - 1], prismatic[j - 1] = lin, True
        else:
            return None
        M = model.jointPlacements[j]
        R0[j - 1], p0[j - 1] = M.rotation, M.translation
        mass[j - 1], lever[j - 1] = model.inertias[j].mass, model.inertias[j].lever
    g = np.array(model.gravity.linear, dtype=float)
    return (R0, p0, axis, prismatic, mass, lever, g)


def dynamics_of(arm: Arm) -> ArmDynamics:
    """The arm's dynamic model (built on first use with the description's payload)."""
    dyn = arm.__dict__.get(_ATTR)
    if dyn is None:
        tool = arm.params.tool
        dyn = ArmDynamics(arm, tool.payload_mass, tool.payload_com)
        _attach(arm, dyn)
    return dyn


def _attach(arm: Arm, dyn: ArmDynamics) -> None:
    global finite_vector, finite_vectors
    finite_vector, finite_vectors = compiled_checks()
    arm.__dict__[_ATTR] = dyn
    arm.__dict__[_BOUND] = (dyn.model, dyn.data)


def set_payload(arm: Arm, mass_kg: float, com_m: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
    """Carry ``mass_kg`` (kg) at the tool, its centre of mass at ``com_m`` (m, in the tool frame), from now on.

    Changes this arm's dynamics in place (every later torque, check and timing sees it); 0 removes
    the payload. :meth:`~arm5_pin.description.params.ArmParams.with_payload` makes a description
    that carries it instead.

    Raises:
        ParamsError: A negative or non-finite mass, or a centre of mass that is not three finite numbers.
    """
    from ..description.inertial import check_mass

    mass = check_mass(mass_kg, "payload_kg", None)
    try:
        com = np.asarray(com_m, dtype=float) if not isinstance(com_m, str) else np.array([np.nan])
    except (TypeError, ValueError):
        com = np.array([np.nan])
    if com.shape != (3,) or not np.isfinite(com).all():
        raise ParamsError("payload_com_m", f"expected three finite numbers (m), got {com_m!r}")
    _attach(arm, ArmDynamics(arm, mass, com))


def payload(arm: Arm) -> tuple[float, np.ndarray]:
    """The arm's payload: mass (kg) and centre of mass in the tool frame (m)."""
    dyn = dynamics_of(arm)
    return dyn.payload_mass, dyn.payload_com.copy()


def _dyn(arm: Arm) -> ArmDynamics:
    try:
        return arm._arm5_dynamics  # type: ignore[attr-defined]
    except AttributeError:
        return dynamics_of(arm)


def _inputs(arm: Arm, *named: tuple[str, object]) -> tuple[tuple[int, ...], list[np.ndarray]]:
    """The inputs checked (finite numbers, last axis n), broadcast together: (batch shape, flattened (N, n) each)."""
    arrays = [arm.check_q(x, field=name, batched=True) for name, x in named]
    try:
        shape = np.broadcast_shapes(*(a.shape for a in arrays))
    except ValueError:
        shapes = ", ".join(f"{name} {a.shape}" for (name, _), a in zip(named, arrays, strict=True))
        raise ConfigurationError(named[-1][0], f"shapes do not broadcast: {shapes}") from None
    flat = [np.ascontiguousarray(np.broadcast_to(a, shape).reshape(-1, arm.nq)) for a in arrays]
    return shape[:-1], flat


def gravity_torque(arm: Arm, q: np.ndarray) -> np.ndarray:
    """g(q): joint torques (N m) that hold the arm still against gravity, ``(..., n)`` -> ``(..., n)``.

    Raises:
        ConfigurationError: ``q`` is not finite numbers with last axis n.
    """
    try:  # one contiguous vector of finite float64: straight to Pinocchio (else, or a first call: below)
        if finite_vector(q):  # another type, shape or layout: TypeError
            m, d = arm._arm5_model_data  # type: ignore[attr-defined]
            return _gravity(m, d, q)  # Pinocchio checks the length; it returns a new array
    except (AttributeError, ValueError, TypeError, RuntimeError):
        pass
    dyn = _dyn(arm)
    batch, (flat,) = _inputs(arm, ("q", q))
    return dyn.gravity_batch(flat).reshape(*batch, arm.nq)


def inverse_dynamics(arm: Arm, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """tau = M(q) qdd + C(q, qd) qd + g(q) (N m) for ``q`` (rad), ``qd`` (rad/s), ``qdd`` (rad/s^2), batched.

    Raises:
        ConfigurationError: An input is not finite numbers with last axis n, or the shapes do not broadcast.
    """
    try:  # three contiguous vectors of finite float64 (else TypeError or False): straight to Pinocchio
        if finite_vectors(q, qd, qdd):
            m, d = arm._arm5_model_data  # type: ignore[attr-defined]
            return _rnea(m, d, q, qd, qdd)
    except (AttributeError, ValueError, TypeError, RuntimeError):
        pass
    dyn = _dyn(arm)
    n = dyn.nq
    batch, (Q, V, A) = _inputs(arm, ("q", q), ("qd", qd), ("qdd", qdd))
    out = np.empty_like(Q)
    for k in range(Q.shape[0]):
        out[k] = _rnea(dyn.model, dyn.data, Q[k], V[k], A[k])
    return out.reshape(*batch, n)


def nonlinear_effects(arm: Arm, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """h(q, qd) = C(q, qd) qd + g(q) (N m), batched."""
    dyn = dynamics_of(arm)
    batch, (Q, V) = _inputs(arm, ("q", q), ("qd", qd))
    out = np.empty_like(Q)
    for k in range(Q.shape[0]):
        out[k] = _nle(dyn.model, dyn.data, Q[k], V[k])
    return out.reshape(*batch, arm.nq)


def mass_matrix(arm: Arm, q: np.ndarray) -> np.ndarray:
    """M(q) (kg m^2), symmetric positive definite: ``(..., n)`` -> ``(..., n, n)``."""
    try:  # as in gravity_torque (the check is on q: M does not depend on the first joint's value)
        if finite_vector(q):
            m, d = arm._arm5_model_data  # type: ignore[attr-defined]
            return _crba(m, d, q)
    except (AttributeError, ValueError, TypeError, RuntimeError):
        pass
    dyn = _dyn(arm)
    n = dyn.nq
    batch, (Q,) = _inputs(arm, ("q", q))
    out = np.empty((Q.shape[0], n, n))
    for k in range(Q.shape[0]):
        out[k] = _crba(dyn.model, dyn.data, Q[k])
    return out.reshape(*batch, n, n)


def forward_dynamics(arm: Arm, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """qdd = M(q)^-1 (tau - C(q, qd) qd - g(q)) (rad/s^2) under joint torques ``tau`` (N m), batched."""
    try:  # as in inverse_dynamics
        if finite_vectors(q, qd, tau):
            m, d = arm._arm5_model_data  # type: ignore[attr-defined]
            return _aba(m, d, q, qd, tau)
    except (AttributeError, ValueError, TypeError, RuntimeError):
        pass
    dyn = _dyn(arm)
    n = dyn.nq
    batch, (Q, V, T) = _inputs(arm, ("q", q), ("qd", qd), ("tau", tau))
    out = np.empty_like(Q)
    for k in range(Q.shape[0]):
        out[k] = _aba(dyn.model, dyn.data, Q[k], V[k], T[k])
    return out.reshape(*batch, n)


def static_torque(arm: Arm, q: np.ndarray, wrench: object) -> np.ndarray:
    """tau = J(q)^T w (N m): the joint torques that make the tool exert ``wrench`` on its surroundings.

    Args:
        q: Configuration(s) (rad), ``(..., n)``.
        wrench: ``(..., 6)``: force (N) then moment (N m), in the base frame's axes, the moment about
            the tool frame's origin (the paper's Jacobian, ``LOCAL_WORLD_ALIGNED``). To hold a load
            of weight W hanging at the tool, the tool pushes up: ``w = (0, 0, W, 0, 0, 0)``.

    Raises:
        ConfigurationError: ``q`` or ``wrench`` malformed, or their shapes do not broadcast.
    """
    qq = arm.check_q(q, batched=True)
    w = np.asarray(wrench, dtype=float) if not isinstance(wrench, str) else np.array(wrench)
    if w.dtype.kind != "f" or w.ndim < 1 or w.shape[-1] != 6 or not np.isfinite(w).all():
        raise ConfigurationError("wrench", f"expected finite (..., 6) force (N) and moment (N m), got {wrench!r:.200}")
    J = arm.jacobian(qq)
    try:
        return np.einsum("...ji,...j->...i", J, w)
    except ValueError:
        raise ConfigurationError("wrench", f"shape {w.shape} does not broadcast with q {qq.shape}") from None


def _install() -> None:
    """Make the quantities methods of :class:`~arm5_pin.kinematics.model.Arm`."""
    from ..kinematics.model import Arm

    for f in (
        gravity_torque,
        inverse_dynamics,
        mass_matrix,
        forward_dynamics,
        nonlinear_effects,
        static_torque,
        set_payload,
    ):
        setattr(Arm, f.__name__, f)
    Arm.payload = property(payload, doc=payload.__doc__)  # type: ignore[attr-defined]


__all__ = [
    "ArmDynamics",
    "dynamics_of",
    "forward_dynamics",
    "gravity_torque",
    "inverse_dynamics",
    "mass_matrix",
    "nonlinear_effects",
    "payload",
    "set_payload",
    "static_torque",
]
