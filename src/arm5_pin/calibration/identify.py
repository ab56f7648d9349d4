"""Identify DH parameters (joint zero offsets, link lengths) from measured tool positions.

The data: for N recorded joint readings q_k (what the servos were told, through the servo
calibration) the tool position p_k measured outside (touching known points, a ruler, a
camera). The model's tool position f(q, theta) depends on the DH parameters theta; the
identification solves

    min_theta  sum_k |p_k - f(q_k, theta)|^2

by Gauss-Newton on the analytic derivatives from Pinocchio's kinematics of the current model:

* a joint zero offset moves the tool like the joint itself: d f / d theta_offset_i is column i
  of the tool Jacobian (linear rows, ``LOCAL_WORLD_ALIGNED``);
* d_i translates everything after DH frame i-1 along its z axis: d f / d d_i = z_{i-1};
* a_i translates along the x axis of DH frame i: d f / d a_i = x_i.

Not every parameter can be told from the data (the roll joint's offset never moves a tool on
its axis; two offsets of parallel joints trade off against a common change, ...). The
identification Jacobian (columns scaled to unit norm) is searched column by column in the
order of ``kinds`` (joint offsets first, by default): a parameter is identified when its
column adds a direction the ones before do not span (smallest singular value of the scaled
columns above ``rank_tol`` x 1000). Where parameters trade off (the wrist pitch's offset and
its ``a`` both move a tool on the roll axis sideways, to first order), the one earlier in
``kinds`` is kept; the rest stay at their nominal values and are reported as not
identifiable, with the rank and the condition number of what is identified.
 The parameters' standard deviations come from the residual's
variance and (J^T J)^-1.

Example:
    >>> import numpy as np
    >>> from arm5_pin.description.params import ArmParams
    >>> from arm5_pin import Arm
    >>> nominal = ArmParams.default()
    >>> q = Arm(nominal).random_configuration(30, rng=1)
    >>> true = nominal.with_dh(lambda i, r: replace(r, theta_offset=r.theta_offset + 0.01 * (i == 1)))
    >>> p = np.array([Arm(true).fk(x)[:3, 3] for x in q])
    >>> fit = identify(nominal, q, p)
    >>> round(float(np.degrees(fit.params.joints[1].dh.theta_offset)), 4)
    0.573
"""

from __future__ import annotations

import csv
import logging
import math
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import numpy as np

from .. import _validate
from ..description.params import ArmParams
from ..description.toml_edit import TomlDocument
from ..exceptions import InputError
from ..kinematics.model import Arm

log = logging.getLogger(__name__)

#: Most Gauss-Newton iterations :func:`identify` runs (it converges in a handful).
MAX_ITERATIONS = 1000
#: The parameter kinds that can be identified: per joint, its DH theta offset, a and d.
KINDS = ("theta_offset", "a", "d")
_UNITS = {"theta_offset": ("deg", math.degrees), "a": ("mm", lambda x: 1e3 * x), "d": ("mm", lambda x: 1e3 * x)}


class CalibrationDataError(InputError):
    """Measurements that cannot be used (shape, too few, not finite; the field is named)."""


@dataclass(kw_only=True)
class KinematicFit:
    """The result of :func:`identify` (built by keyword; a fit that cannot be made raises, so it
    has no status: ``identified`` and ``not_identifiable`` say what the data determine).

    Attributes:
        params: The corrected description (identified parameters changed, the rest nominal).
        nominal: The description the identification started from.
        names: ``kind:joint`` of every candidate parameter.
        identified: Names of the parameters the data determine.
        not_identifiable: The others (kept at their nominal values).
        rank: Numerical rank of the scaled identification Jacobian.
        condition: Its condition number over the identified columns.
        delta: Change of each identified parameter (rad or m), in ``identified`` order.
        std: Standard deviation of each (rad or m).
        rms_before, rms_after: RMS of the position residual before and after (m).
        max_before, max_after: Largest residual (m).
        iterations: Gauss-Newton iterations.
    """

    params: ArmParams
    nominal: ArmParams
    names: list[str]
    identified: list[str]
    not_identifiable: list[str]
    rank: int
    condition: float
    delta: np.ndarray
    std: np.ndarray
    rms_before: float
    rms_after: float
    max_before: float
    max_after: float
    iterations: int

    def to_dict(self) -> dict:
        """Plain data (SI units) for JSON."""
        return {
            "identified": {
                n: {"delta": float(d), "std": float(s)}
                for n, d, s in zip(self.identified, self.delta, self.std, strict=True)
            },
            "not_identifiable": self.not_identifiable,
            "rank": self.rank,
            "condition": self.condition,
            "rms_before_m": self.rms_before,
            "rms_after_m": self.rms_after,
            "max_before_m": self.max_before,
            "max_after_m": self.max_after,
            "iterations": self.iterations,
        }

    def report(self) -> str:
        """A table for a person (deg and mm)."""
        lines = [
            f"identification Jacobian: rank {self.rank} of {len(self.names)}, condition {self.condition:.3g}",
            f"residual RMS {self.rms_before * 1e3:.3f} mm -> {self.rms_after * 1e3:.3f} mm "
            f"(largest {self.max_before * 1e3:.3f} -> {self.max_after * 1e3:.3f} mm)",
            f"{'parameter':<22} {'change':>10} {'std':>9}",
        ]
        for n, d, s in zip(self.identified, self.delta, self.std, strict=True):
            unit, conv = _UNITS[n.split(":")[0]]
            lines.append(f"{n:<22} {conv(d):>+10.4f} {conv(s):>9.4f} {unit}")
        if self.not_identifiable:
            lines.append("not identifiable from these data (kept): " + ", ".join(self.not_identifiable))
        return "\n".join(lines)


def _apply(params: ArmParams, names: list[str], values: np.ndarray) -> ArmParams:
    changes: dict[int, dict[str, float]] = {}
    for name, v in zip(names, values, strict=True):
        kind, j = name.split(":")
        changes.setdefault(params.joint_names.index(j), {})[kind] = float(v)

    def change(i, row):
        c = changes.get(i, {})
        return replace(
            row,
            theta_offset=row.theta_offset + c.get("theta_offset", 0.0),
            a=row.a + c.get("a", 0.0),
            d=row.d + c.get("d", 0.0),
        )

    return params.with_dh(change)


def _model(arm: Arm, q: np.ndarray, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Tool positions ``(N, 3)`` and the identification Jacobian ``(3N, P)``."""
    n = arm.nq
    P = np.empty((len(q), 3))
    J = np.empty((len(q), 3, len(names)))
    idx = [(k.split(":")[0], arm.joint_names.index(k.split(":")[1])) for k in names]
    for s, qs in enumerate(q):
        frames = arm.frame_poses(qs, arm.dh_frames)
        P[s] = frames[arm.dh_frames[n]][:3, 3]
        Jv = arm.jacobian(qs)[:3]
        for c, (kind, i) in enumerate(idx):
            if kind == "theta_offset":
                J[s, :, c] = Jv[:, i]
            elif kind == "d":
                J[s, :, c] = frames[arm.dh_frames[i]][:3, 2]
            else:
                J[s, :, c] = frames[arm.dh_frames[i + 1]][:3, 0]
    return P, J.reshape(-1, len(names))


def identify(
    params: ArmParams,
    q: np.ndarray,
    positions: np.ndarray,
    kinds: tuple[str, ...] = KINDS,
    *,
    rank_tol: float = 1e-6,
    max_iterations: int = 20,
) -> KinematicFit:
    """Identify DH parameters from joint readings ``q`` (N, n; rad) and tool positions (N, 3; m).

    Args:
        params: The nominal description.
        kinds: Which parameter kinds to consider (of :data:`KINDS`).
        rank_tol: Relative singular-value threshold (times 1000) for a column to add a
            direction, in (0, 1].
        max_iterations: Gauss-Newton iterations at most, an integer in [1, :data:`MAX_ITERATIONS`].

    Raises:
        CalibrationDataError: Bad shapes, values that are not numbers (strings, booleans) or
            not finite, unknown kinds, a bad ``rank_tol`` or ``max_iterations`` (each named),
            a URDF arm, or fewer measurements than could identify anything.
    """
    if not isinstance(params, ArmParams):
        raise CalibrationDataError("params", f"expected an ArmParams, got {type(params).__name__}")
    if not params.has_dh:
        raise CalibrationDataError("params", "identify() corrects DH rows; this arm is described by a URDF")
    q = _validate.array(q, "q", error=CalibrationDataError, what="joint angles")
    p = _validate.array(positions, "positions", error=CalibrationDataError, what="tool positions")
    n = params.n_joints
    if q.ndim != 2 or q.shape[1] != n:
        raise CalibrationDataError("q", f"expected (N, {n}) joint angles, got {q.shape}")
    if p.shape != (q.shape[0], 3):
        raise CalibrationDataError("positions", f"expected ({q.shape[0]}, 3) tool positions, got {p.shape}")
    if isinstance(kinds, str) or not isinstance(kinds, tuple | list):
        raise CalibrationDataError("kinds", f"expected a tuple of some of {', '.join(KINDS)}, got {kinds!r}")
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        raise CalibrationDataError("kinds", f"expected some of {', '.join(KINDS)}, got {list(kinds)}")
    rank_tol = _validate.positive(rank_tol, "rank_tol", error=CalibrationDataError, maximum=1.0)
    max_iterations = _validate.integer(
        max_iterations, "max_iterations", error=CalibrationDataError, minimum=1, maximum=MAX_ITERATIONS
    )
    names = [f"{k}:{j}" for k in kinds for j in params.joint_names]
    if 3 * len(q) < 2:
        raise CalibrationDataError("q", "too few measurements")

    arm = Arm(params)
    P0, J = _model(arm, q, names)
    r0 = (p - P0).ravel()
    scale = np.linalg.norm(J, axis=0)
    usable = scale > 1e-12
    # greedy in the order of ``kinds`` (joint offsets first by default): a column is taken
    # when it adds a direction the columns taken so far do not span
    cols_list: list[int] = []
    for c in np.flatnonzero(usable):
        trial = J[:, [*cols_list, c]] / scale[[*cols_list, c]]
        sv = np.linalg.svd(trial, compute_uv=False)
        if sv[-1] > rank_tol * max(1.0, sv[0]) * 1e3:
            cols_list.append(int(c))
    rank = len(cols_list)
    cols = np.array(sorted(cols_list), dtype=int)
    identified = [names[c] for c in cols]
    not_ident = [nm for c, nm in enumerate(names) if c not in set(cols)]
    if len(r0) <= len(identified):
        raise CalibrationDataError("q", f"{len(q)} measurements cannot determine {len(identified)} parameters")

    x = np.zeros(len(identified))
    iterations = 0
    for iterations in range(1, max_iterations + 1):  # noqa: B007 (reported after the loop)
        cur = _apply(params, identified, x)
        P, Jc = _model(Arm(cur), q, identified)
        r = (p - P).ravel()
        step, *_ = np.linalg.lstsq(Jc, r, rcond=None)
        x = x + step
        if np.max(np.abs(step)) < 1e-12:
            break
    cur = _apply(params, identified, x)
    P, Jc = _model(Arm(cur), q, identified)
    r = (p - P).ravel()
    dof = max(1, len(r) - len(identified))
    sigma2 = float(r @ r) / dof
    cov = sigma2 * np.linalg.inv(Jc.T @ Jc)
    sv = np.linalg.svd(Jc / np.linalg.norm(Jc, axis=0), compute_uv=False)
    res0 = np.linalg.norm((p - P0), axis=1)
    res1 = np.linalg.norm(r.reshape(-1, 3), axis=1)
    fit = KinematicFit(
        params=replace(cur, source=params.source),
        nominal=params,
        names=names,
        identified=identified,
        not_identifiable=not_ident,
        rank=rank,
        condition=float(sv[0] / sv[-1]) if sv.size else math.inf,
        delta=x,
        std=np.sqrt(np.diag(cov)),
        rms_before=float(np.sqrt(np.mean(res0**2))),
        rms_after=float(np.sqrt(np.mean(res1**2))),
        max_before=float(res0.max()),
        max_after=float(res1.max()),
        iterations=iterations,
    )
    log.info("kinematic calibration: rank %d/%d, RMS %.3g -> %.3g m", rank, len(names), fit.rms_before, fit.rms_after)
    return fit


def read_measurements(path: str | Path, params: ArmParams) -> tuple[np.ndarray, np.ndarray]:
    """Read a CSV with a header ``joint1..jointN`` (deg) and ``x, y, z`` (m); returns (q [rad], p [m]).

    Raises:
        CalibrationDataError: A missing column or a value that is not a number (row named).
    """
    cols = [*params.joint_names, "x", "y", "z"]
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise CalibrationDataError(str(path), "no measurements")
    missing = [c for c in cols if c not in rows[0]]
    if missing:
        raise CalibrationDataError(str(path), f"missing column {missing[0]!r} (header: {', '.join(cols)})")
    data = np.empty((len(rows), len(cols)))
    for k, row in enumerate(rows):
        for c, name in enumerate(cols):
            try:
                data[k, c] = float(row[name])
            except (TypeError, ValueError) as exc:
                raise CalibrationDataError(f"{path}:{k + 2}", f"{name} = {row[name]!r} is not a number") from exc
    return np.radians(data[:, : params.n_joints]), data[:, params.n_joints :]


def write_description(fit: KinematicFit, output: str | Path, template: str | Path | None = None) -> Path:
    """Write the corrected description: ``template`` (default: the packaged file) with the
    identified ``theta_offset_deg``, ``a_m`` and ``d_m`` replaced (tomlkit: comments kept)."""
    if template is None:
        text = resources.files("arm5_pin").joinpath("data/arm5.toml").read_text("utf-8")
    else:
        text = Path(template).read_text(encoding="utf-8")
    doc = TomlDocument.parse(text)
    for k, spec in enumerate(fit.params.joints):
        for key, value in (
            ("theta_offset_deg", round(math.degrees(spec.dh.theta_offset), 6)),
            ("a_m", round(spec.dh.a, 7)),
            ("d_m", round(spec.dh.d, 7)),
        ):
            old = doc.get(("joints", k, key), None)
            if old is None and key == "theta_offset_deg" and value == 0.0:
                continue
            if old is not None and abs(float(old) - value) < 1e-12:
                continue
            doc.set(("joints", k, key), value)
    # still a valid description, or nothing is written
    return doc.write(output, check=lambda t: ArmParams.from_toml(t, source=str(output)))
