"""`Arm`: the Pinocchio model of the arm, with forward kinematics, Jacobians and velocities.

The model is built from the URDF generated from the arm's description, so the DH table is
the only source of the geometry. Frames: ``base_link``, ``link1``..``link<n>`` (the frame of
joint i, turned by q_i), ``tool0`` (DH frame n), plus operational frames ``dh0``..``dh<n>`` at
the DH frames for cross-checks against the paper's o_i and z_i.

Jacobian references (rows are linear velocity, then angular velocity):

* ``"world_aligned"`` — axes of ``base_link``, reference point at the frame origin: the
  paper's Eq. 14 (Pinocchio's ``LOCAL_WORLD_ALIGNED``);
* ``"local"`` — axes and reference point of the frame itself (``LOCAL``);
* ``"world"`` — the spatial Jacobian, axes of ``base_link`` and reference point at its
  origin (``WORLD``).

Example:
    >>> import numpy as np
    >>> arm = Arm.default()
    >>> q = np.radians([90.0, 90.0, 0.0, 0.0, 90.0])
    >>> np.round(arm.fk(q)[:3, 3], 3) + 0.0  # upper arm vertical, tool along +y
    array([0.  , 0.15, 0.31])
    >>> arm.jacobian(q).shape
    (6, 5)
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np
import pinocchio as pin

from ..description.params import ArmParams
from ..description.urdf import urdf_from_params
from ..exceptions import ConfigurationError, FrameNotFoundError

Reference = Literal["world_aligned", "local", "world"]

_REFERENCES: dict[str, pin.ReferenceFrame] = {
    "world_aligned": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
    "local": pin.ReferenceFrame.LOCAL,
    "world": pin.ReferenceFrame.WORLD,
}


_forward_kinematics = pin.forwardKinematics
_update_frame_placement = pin.updateFramePlacement
_compute_frame_jacobian = pin.computeFrameJacobian


class Twist(NamedTuple):
    """Velocity of a frame: ``linear`` (m/s) and ``angular`` (rad/s), each ``(..., 3)``."""

    linear: np.ndarray
    angular: np.ndarray


def _dh_placement(a: float, alpha: float, d: float) -> pin.SE3:
    """Tz(d) Tx(a) Rx(alpha): DH frame i relative to the frame of joint i."""
    c, s = np.cos(alpha), np.sin(alpha)
    R = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    return pin.SE3(R, np.array([a, 0.0, d]))


class Arm:
    """A serial revolute arm as a Pinocchio model, built from an :class:`ArmParams`.

    Attributes:
        params: The description the model was built from.
        model: The ``pinocchio.Model``.
        data: The ``pinocchio.Data`` used by every call (an ``Arm`` is not thread-safe; give
            each thread its own).
        urdf: The URDF text the model was built from.
    """

    def __init__(self, params: ArmParams | None = None) -> None:
        self.params = params if params is not None else ArmParams.default()
        self.urdf = urdf_from_params(self.params)
        self.model: pin.Model = pin.buildModelFromXML(self.urdf)
        n = self.params.n_joints
        for i in range(n + 1):
            if i == 0:
                parent_joint, parent_frame, placement = 0, self.model.getFrameId("base_link"), pin.SE3.Identity()
            else:
                row = self.params.joints[i - 1].dh
                parent_joint = self.model.getJointId(self.params.joints[i - 1].name)
                parent_frame = self.model.getFrameId(f"link{i}")
                placement = _dh_placement(row.a, row.alpha, row.d)
            self.model.addFrame(pin.Frame(f"dh{i}", parent_joint, parent_frame, placement, pin.FrameType.OP_FRAME))
        self.data: pin.Data = self.model.createData()
        self.nq: int = self.model.nq
        self.lower: np.ndarray = self.params.lower
        self.upper: np.ndarray = self.params.upper
        self.velocity_limit: np.ndarray = self.params.velocity_limit
        self.acceleration_limit: np.ndarray = self.params.acceleration_limit
        self._tool_id = self.model.getFrameId("tool0")
        self._frame_ids = {f.name: k for k, f in enumerate(self.model.frames) if f.name != "universe"}

    # -- construction ------------------------------------------------------------------
    @classmethod
    def default(cls) -> Arm:
        """The paper's arm (Table 1) with its default limits."""
        return cls(ArmParams.default())

    @classmethod
    def from_file(cls, path: str | Path) -> Arm:
        """An arm from a description file (TOML, see ``data/arm5.toml``)."""
        return cls(ArmParams.load(path))

    # -- names -------------------------------------------------------------------------
    @property
    def joint_names(self) -> list[str]:
        """Joint names in chain order."""
        return self.params.joint_names

    @property
    def link_frames(self) -> list[str]:
        """``base_link``, ``link1``..``link<n>``, ``tool0``."""
        return ["base_link"] + [f"link{i}" for i in range(1, self.nq + 1)] + ["tool0"]

    @property
    def dh_frames(self) -> list[str]:
        """``dh0``..``dh<n>``: the DH frames of the paper (``dh<n>`` coincides with ``tool0``)."""
        return [f"dh{i}" for i in range(self.nq + 1)]

    @property
    def frame_names(self) -> list[str]:
        """Every named frame of the model."""
        return list(self._frame_ids)

    def frame_id(self, name: str) -> int:
        """Pinocchio frame index of ``name``.

        Raises:
            FrameNotFoundError: No frame has that name.
        """
        try:
            return self._frame_ids[name]
        except KeyError:
            raise FrameNotFoundError(name, self.link_frames + self.dh_frames) from None

    # -- input checks ------------------------------------------------------------------
    def check_q(self, q: object, field: str = "q", batched: bool = False) -> np.ndarray:
        """Return ``q`` as a float array of shape ``(nq,)`` (or ``(..., nq)`` if ``batched``).

        Raises:
            ConfigurationError: Wrong shape, not numeric, NaN or infinite entries.
        """
        if type(q) is not np.ndarray or q.dtype != np.float64:
            try:
                q = np.asarray(q, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ConfigurationError(field, f"expected {self.nq} numbers, got {q!r}") from exc
        if q.shape != (self.nq,) and not (batched and q.ndim >= 1 and q.shape[-1] == self.nq):
            want = f"(..., {self.nq})" if batched else f"({self.nq},)"
            raise ConfigurationError(field, f"expected shape {want}, got {q.shape}")
        if q.ndim == 1:
            if not np.isfinite(q).all():
                bad = int(np.flatnonzero(~np.isfinite(q))[0])
                raise ConfigurationError(field, f"entry {bad} is {q[bad]}; joint values must be finite")
        elif not np.isfinite(q).all():
            bad = np.argwhere(~np.isfinite(q))[0]
            raise ConfigurationError(field, f"entry {tuple(int(b) for b in bad)} is not finite")
        return q

    def within_limits(self, q: np.ndarray, tol: float = 1e-12) -> bool | np.ndarray:
        """Whether ``q`` (rad) lies within the joint limits, widened by ``tol`` (rad).

        Takes ``(nq,)`` (returns a bool) or ``(..., nq)`` (returns a bool array).
        """
        q = self.check_q(q, batched=True)
        ok = np.all((q >= self.lower - tol) & (q <= self.upper + tol), axis=-1)
        return bool(ok) if ok.ndim == 0 else ok

    def clip_to_limits(self, q: np.ndarray) -> np.ndarray:
        """``q`` (rad) clipped into the joint limits."""
        return np.clip(self.check_q(q, batched=True), self.lower, self.upper)

    def neutral(self) -> np.ndarray:
        """The middle of every joint's range (rad)."""
        return 0.5 * (self.lower + self.upper)

    def random_configuration(self, n: int | None = None, rng: np.random.Generator | int | None = None) -> np.ndarray:
        """Uniform random configuration(s) within the limits: ``(nq,)`` or ``(n, nq)`` (rad)."""
        rng = np.random.default_rng(rng)
        size = (self.nq,) if n is None else (n, self.nq)
        return rng.uniform(self.lower, self.upper, size=size)

    # -- forward kinematics ------------------------------------------------------------
    def fk(self, q: np.ndarray) -> np.ndarray:
        """Pose of ``tool0`` in ``base_link``: ``(nq,)`` -> ``(4, 4)``, or ``(..., nq)`` -> ``(..., 4, 4)``.

        Out-of-limit configurations are allowed (see :meth:`within_limits`). Positions in m.
        """
        try:  # fast path: a finite 1-D array (NaN or inf make the sum's product with 0 NaN)
            if sum(q.tolist()) * 0.0 == 0.0:
                _forward_kinematics(self.model, self.data, q)
                return _update_frame_placement(self.model, self.data, self._tool_id).homogeneous
        except (AttributeError, TypeError, ValueError):
            pass  # not an array, not 1-D, or the wrong length: the checked path says what is wrong
        return self.frame_pose(q, "tool0")

    def frame_pose(self, q: np.ndarray, name: str) -> np.ndarray:
        """Pose of frame ``name`` in ``base_link`` (4x4, m), batched like :meth:`fk`."""
        fid = self._tool_id if name == "tool0" else self.frame_id(name)
        q = self.check_q(q, batched=True)
        model, data = self.model, self.data
        if q.ndim == 1:
            pin.forwardKinematics(model, data, q)
            return pin.updateFramePlacement(model, data, fid).homogeneous
        flat = q.reshape(-1, self.nq)
        out = np.empty((flat.shape[0], 4, 4))
        for k, qk in enumerate(flat):
            pin.forwardKinematics(model, data, qk)
            out[k] = pin.updateFramePlacement(model, data, fid).homogeneous
        return out.reshape(q.shape[:-1] + (4, 4))

    def frame_poses(self, q: np.ndarray, names: Iterable[str] | None = None) -> dict[str, np.ndarray]:
        """Poses (4x4, m) of several frames for one configuration; default: :attr:`link_frames`."""
        q = self.check_q(q)
        names = list(self.link_frames if names is None else names)
        ids = [self.frame_id(n) for n in names]
        pin.framesForwardKinematics(self.model, self.data, q)
        return {n: self.data.oMf[i].homogeneous.copy() for n, i in zip(names, ids, strict=True)}

    # -- velocity kinematics -----------------------------------------------------------
    def jacobian(self, q: np.ndarray, reference: Reference = "world_aligned", frame: str = "tool0") -> np.ndarray:
        """Geometric Jacobian of ``frame``: ``(nq,)`` -> ``(6, nq)``, or ``(..., nq)`` -> ``(..., 6, nq)``.

        Rows are linear (m/s per rad/s) then angular (rad/s per rad/s). ``"world_aligned"``
        is the paper's Eq. 14; see the module docstring for the other references.
        """
        rf = _REFERENCES.get(reference)
        if rf is None:
            raise ValueError(f"reference: expected one of {', '.join(_REFERENCES)}, got {reference!r}")
        fid = self._tool_id if frame == "tool0" else self.frame_id(frame)
        try:  # fast path, as in fk()
            if sum(q.tolist()) * 0.0 == 0.0:
                return _compute_frame_jacobian(self.model, self.data, q, fid, rf)
        except (AttributeError, TypeError, ValueError):
            pass
        q = self.check_q(q, batched=True)
        if q.ndim == 1:
            return pin.computeFrameJacobian(self.model, self.data, q, fid, rf)
        flat = q.reshape(-1, self.nq)
        out = np.empty((flat.shape[0], 6, self.nq))
        for k, qk in enumerate(flat):
            out[k] = pin.computeFrameJacobian(self.model, self.data, qk, fid, rf)
        return out.reshape(q.shape[:-1] + (6, self.nq))

    def velocity(
        self, q: np.ndarray, qd: np.ndarray, reference: Reference = "world_aligned", frame: str = "tool0"
    ) -> Twist:
        """Velocity of ``frame`` for joint rates ``qd`` (rad/s): v = J(q) qd (Eq. 11).

        Returns:
            :class:`Twist` with ``linear`` (m/s) and ``angular`` (rad/s).
        """
        q = self.check_q(q, batched=True)
        qd = self.check_q(qd, field="qd", batched=True)
        J = self.jacobian(q, reference, frame)
        twist = np.einsum("...ij,...j->...i", J, qd)
        return Twist(twist[..., :3], twist[..., 3:])

    def singular_values(self, q: np.ndarray) -> np.ndarray:
        """Singular values of the paper's Jacobian (``world_aligned`` at ``tool0``), descending.

        The Jacobian mixes units (m/rad in the linear rows, 1 in the angular rows), so these are
        too; the count of non-zero ones is the rank.
        """
        return np.linalg.svd(self.jacobian(q), compute_uv=False)

    def manipulability(self, q: np.ndarray, kind: Literal["full", "translational"] = "full") -> float | np.ndarray:
        """Yoshikawa's manipulability measure.

        ``"translational"``: sqrt(det(Jv Jv^T)) of the 3x5 linear part (m^3). ``"full"``: the
        6x5 Jacobian has more rows than columns, so det(J J^T) is always 0; the measure is then
        sqrt(det(J^T J)), the product of the five singular values (mixed units). Both vanish
        exactly at singular configurations.
        """
        J = self.jacobian(q)
        if kind == "translational":
            Jv = J[..., :3, :]
            return np.sqrt(np.maximum(np.linalg.det(Jv @ np.swapaxes(Jv, -1, -2)), 0.0))
        if kind == "full":
            return np.prod(np.linalg.svd(J, compute_uv=False), axis=-1)
        raise ValueError(f"kind: expected 'full' or 'translational', got {kind!r}")

    def is_singular(self, q: np.ndarray, tol: float = 1e-6) -> bool | np.ndarray:
        """Whether the paper's Jacobian loses rank at ``q``: smallest singular value below ``tol``.

        The arm is singular with the elbow stretched (q3 = 0) or folded so that the wrist
        centre sits on the base axis, among others.
        """
        smallest = self.singular_values(q)[..., -1]
        out = smallest < tol
        return bool(out) if np.ndim(out) == 0 else out

    def __repr__(self) -> str:
        return f"Arm({self.params.name!r}, nq={self.nq}, source={self.params.source!r})"
