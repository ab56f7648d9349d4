"""Cross-validation of the Pinocchio model against independent routes to the same numbers.

For random configurations (uniform over a full turn of every joint, limits ignored, since the
equations hold everywhere) compare:

* Pinocchio's ``tool0`` and every DH frame with the generic DH product (:func:`dh.dh_frames`),
  and every link frame and ``tool0`` with yourdfpy's reading of the same URDF;
* for the paper's geometry, ``tool0`` with the paper's m11..m34, the DH frame origins and axes
  with its o_0..o_5 and z_0..z_4, and the Jacobian in all three references with Eq. 14;
* the Jacobian with central finite differences of the forward kinematics;
* the paper's conclusions as properties: the end-effector velocity does not depend on d1, the
  linear velocity does not depend on theta5, the angular velocity on no link length.

Position errors are in m, rotation errors in rad (angle of the relative rotation), Jacobian
errors in the Jacobian's own units (m/rad or rad/rad).

Example:
    >>> report = cross_validate(samples=50, seed=1)
    >>> report.success, report.status
    (True, <CheckStatus.AGREE: 'agree'>)
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from .._deprecation import renamed_attribute
from ..exceptions import ParamsError
from . import dh
from .model import Arm

log = logging.getLogger(__name__)

#: Default tolerance of every comparison (m, rad, or Jacobian units).
TOLERANCE = 1e-9
#: Step of the central finite differences (rad); error O(h^2) ~ 1e-11, round-off ~ 1e-11.
FD_STEP = 1e-5


@dataclass(frozen=True)
class Comparison:
    """One comparison: the largest error over all samples and what it is measured in."""

    name: str
    error: float
    unit: str
    tolerance: float = TOLERANCE

    @property
    def ok(self) -> bool:
        """Whether the largest error is within tolerance."""
        return bool(self.error <= self.tolerance)


class CheckStatus(StrEnum):
    """The outcome of a cross-validation (a ``str``): ``AGREE`` (every comparison within its
    tolerance) or ``DISAGREE``."""

    AGREE = "agree"
    DISAGREE = "disagree"


@dataclass(kw_only=True)
class CheckReport:
    """The outcome of :func:`cross_validate` (built by keyword); ``status`` and ``success`` are
    derived from the comparisons (``ok`` is the old name of ``success``)."""

    samples: int
    seed: int
    comparisons: list[Comparison] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)

    @property
    def status(self) -> CheckStatus:
        """``agree`` when every comparison is within its tolerance, else ``disagree``."""
        return CheckStatus.AGREE if all(c.ok for c in self.comparisons) else CheckStatus.DISAGREE

    @property
    def success(self) -> bool:
        """Whether every comparison is within tolerance."""
        return self.status is CheckStatus.AGREE

    ok = renamed_attribute("success")

    def as_dict(self) -> dict:
        """A JSON-ready summary."""
        return {
            "samples": self.samples,
            "seed": self.seed,
            "ok": self.success,
            "comparisons": [dataclasses.asdict(c) | {"ok": c.ok} for c in self.comparisons],
            "skipped": self.skipped,
        }


def rotation_error(R1: np.ndarray, R2: np.ndarray) -> np.ndarray:
    """Angle (rad) of R1^T R2 for stacked ``(..., 3, 3)`` rotations, accurate near zero."""
    D = np.swapaxes(R1, -1, -2) @ R2
    skew = 0.5 * (D - np.swapaxes(D, -1, -2))
    s = np.stack([skew[..., 2, 1], skew[..., 0, 2], skew[..., 1, 0]], axis=-1)
    c = 0.5 * (np.trace(D, axis1=-2, axis2=-1) - 1.0)
    return np.arctan2(np.linalg.norm(s, axis=-1), c)


def pose_errors(T1: np.ndarray, T2: np.ndarray) -> tuple[float, float]:
    """Largest position (m) and rotation (rad) difference between stacked poses."""
    pos = float(np.max(np.linalg.norm(T1[..., :3, 3] - T2[..., :3, 3], axis=-1)))
    rot = float(np.max(rotation_error(T1[..., :3, :3], T2[..., :3, :3])))
    return pos, rot


def finite_difference_jacobian(fk: Callable[[np.ndarray], np.ndarray], q: np.ndarray, h: float = FD_STEP) -> np.ndarray:
    """World-aligned tool Jacobian from central differences of ``fk`` (``(..., n)`` -> ``(..., 4, 4)``).

    Linear rows: (p(q + h e_k) - p(q - h e_k)) / 2h. Angular rows: the axis-angle vector of
    R(q + h e_k) R(q - h e_k)^T divided by 2h, in base axes.
    """
    q = np.asarray(q, dtype=float)
    n = q.shape[-1]
    J = np.empty(q.shape[:-1] + (6, n))
    for k in range(n):
        step = np.zeros(n)
        step[k] = h
        Tp, Tm = fk(q + step), fk(q - step)
        J[..., :3, k] = (Tp[..., :3, 3] - Tm[..., :3, 3]) / (2 * h)
        D = Tp[..., :3, :3] @ np.swapaxes(Tm[..., :3, :3], -1, -2)
        W = 0.5 * (D - np.swapaxes(D, -1, -2))
        w = np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], axis=-1)  # sin(angle) * axis
        sin = np.linalg.norm(w, axis=-1, keepdims=True)
        angle = np.arcsin(np.clip(sin, 0.0, 1.0))
        scale = np.where(sin > 0, angle / np.where(sin > 0, sin, 1.0), 1.0)
        J[..., 3:, k] = w * scale / (2 * h)
    return J


def _max(x: np.ndarray) -> float:
    return float(np.max(np.abs(x)))


def cross_validate(
    arm: Arm | None = None, samples: int = 2000, seed: int = 0, yourdfpy_samples: int | None = None
) -> CheckReport:
    """Run every comparison on ``samples`` random configurations.

    Args:
        arm: The arm to check (default: the paper's arm).
        samples: Number of random configurations.
        seed: Seed of the random configurations.
        yourdfpy_samples: How many of them go through yourdfpy (slow: ~0.1 ms each); default all.

    Returns:
        A :class:`CheckReport`; the paper's comparisons are listed in ``skipped`` when the arm
        does not have the paper's structure.
    """
    arm = arm if arm is not None else Arm.default()
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-np.pi, np.pi, size=(samples, arm.nq))
    report = CheckReport(samples=samples, seed=seed)
    add = report.comparisons.append

    # -- poses -----------------------------------------------------------------------
    log.info("poses: Pinocchio vs generic DH product (%d configurations)", samples)
    frames = dh.dh_frames(arm.params.dh_table, Q)
    T_tool = arm.fk(Q)
    pos, rot = pose_errors(T_tool, frames[:, -1])
    add(Comparison("tool0 pose: Pinocchio vs DH product (position)", pos, "m"))
    add(Comparison("tool0 pose: Pinocchio vs DH product (rotation)", rot, "rad"))
    pos = rot = 0.0
    for i in range(arm.nq + 1):
        p, r = pose_errors(arm.frame_pose(Q, f"dh{i}"), frames[:, i])
        pos, rot = max(pos, p), max(rot, r)
    add(Comparison("DH frames dh0..dhN: Pinocchio vs DH product (position)", pos, "m"))
    add(Comparison("DH frames dh0..dhN: Pinocchio vs DH product (rotation)", rot, "rad"))

    log.info("poses: Pinocchio vs yourdfpy")
    pos, rot = _yourdfpy_errors(arm, Q[: yourdfpy_samples or samples])
    add(Comparison("link frames + tool0: Pinocchio vs yourdfpy (position)", pos, "m"))
    add(Comparison("link frames + tool0: Pinocchio vs yourdfpy (rotation)", rot, "rad"))

    # -- Jacobians --------------------------------------------------------------------
    log.info("Jacobians: Pinocchio vs finite differences")
    J = arm.jacobian(Q, "world_aligned")
    add(
        Comparison(
            "Jacobian (world_aligned): Pinocchio vs central differences of FK",
            _max(J - finite_difference_jacobian(arm.fk, Q)),
            "m/rad, rad/rad",
        )
    )

    try:
        geometry = dh.PaperGeometry.from_params(arm.params)
    except ParamsError as exc:
        report.skipped.append(f"paper's closed forms: {exc}")
        geometry = None
    if geometry is not None:
        log.info("paper's closed forms")
        pos, rot = pose_errors(T_tool, dh.paper_fk(Q, geometry))
        add(Comparison("tool0 pose: Pinocchio vs paper m11..m34 (position)", pos, "m"))
        add(Comparison("tool0 pose: Pinocchio vs paper m11..m34 (rotation)", rot, "rad"))
        o = np.stack([arm.frame_pose(Q, f"dh{i}")[:, :3, 3] for i in range(6)], axis=1)
        z = np.stack([arm.frame_pose(Q, f"dh{i}")[:, :3, 2] for i in range(5)], axis=1)
        add(Comparison("origins o0..o5: Pinocchio vs paper", _max(o - dh.paper_origins(Q, geometry)), "m"))
        add(Comparison("axes z0..z4: Pinocchio vs paper", _max(z - dh.paper_axes(Q)), "1"))
        Jp = dh.paper_jacobian(Q, geometry)
        add(Comparison("Jacobian (world_aligned): Pinocchio vs paper Eq. 14", _max(J - Jp), "m/rad, rad/rad"))
        R = T_tool[:, :3, :3]
        p = T_tool[:, :3, 3]
        Rt = np.swapaxes(R, -1, -2)
        local = np.concatenate([Rt @ Jp[:, :3], Rt @ Jp[:, 3:]], axis=1)
        add(
            Comparison(
                "Jacobian (local): Pinocchio vs paper Eq. 14 rotated into tool0",
                _max(arm.jacobian(Q, "local") - local),
                "m/rad, rad/rad",
            )
        )
        world = Jp.copy()
        world[:, :3] += np.cross(p[:, :, None], Jp[:, 3:], axis=1)
        add(
            Comparison(
                "Jacobian (world): Pinocchio vs paper Eq. 14 moved to the base origin",
                _max(arm.jacobian(Q, "world") - world),
                "m/rad, rad/rad",
            )
        )
        check_conclusions(arm, Q, J, report)
    return report


def check_conclusions(arm: Arm, Q: np.ndarray, J: np.ndarray, report: CheckReport) -> None:
    """Append the paper's Section 7 conclusions, as properties of the model, to ``report``.

    Args:
        arm: The arm (of the paper's structure).
        Q: ``(N, 5)`` configurations (rad).
        J: ``arm.jacobian(Q)``, the world-aligned Jacobians at ``Q``.
        report: Receives one :class:`Comparison` per conclusion.
    """
    add = report.comparisons.append
    other_d1 = Arm(arm.params.with_dh(lambda i, r: dataclasses.replace(r, d=r.d * 3.0 + 0.2) if i == 0 else r))
    add(
        Comparison(
            "velocity does not depend on d1 (Jacobian change when d1 changes)",
            _max(other_d1.jacobian(Q) - J),
            "m/rad, rad/rad",
        )
    )
    Q5 = Q.copy()
    Q5[:, 4] = np.random.default_rng(report.seed + 1).uniform(-np.pi, np.pi, len(Q))
    add(Comparison("linear velocity does not depend on theta5", _max(arm.jacobian(Q5)[:, :3] - J[:, :3]), "m/rad"))
    scaled = Arm(arm.params.with_dh(lambda i, r: dataclasses.replace(r, a=r.a * 1.7 + 0.01 * i, d=r.d * 0.6 + 0.02)))
    add(
        Comparison(
            "angular velocity does not depend on link lengths", _max(scaled.jacobian(Q)[:, 3:] - J[:, 3:]), "rad/rad"
        )
    )


def _yourdfpy_errors(arm: Arm, Q: np.ndarray) -> tuple[float, float]:
    """Largest pose difference of every link frame and ``tool0`` between Pinocchio and yourdfpy."""
    import io

    import yourdfpy

    robot = yourdfpy.URDF.load(io.StringIO(arm.urdf), build_scene_graph=True, load_meshes=False)
    names = arm.link_frames
    pos = rot = 0.0
    for q in Q:
        robot.update_cfg(dict(zip(arm.joint_names, q, strict=True)))
        ours = arm.frame_poses(q, names)
        for n in names:
            theirs = robot.get_transform(n, "base_link")
            p, r = pose_errors(ours[n], theirs)
            pos, rot = max(pos, p), max(rot, r)
    return pos, rot
