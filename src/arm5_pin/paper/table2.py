"""Table 2 reproduced: the readings of its units, the four cases recovered, the rate estimated.

What is reproduced:

* :func:`recover_cases` — the four cases' joint angles, which the paper shows only in a
  figure, recovered from Table 2 by nonlinear least squares (theta5 = 90 deg as stated), with
  every branch found from many starts; :func:`weigh_interpretations` settles the units
  question from the residuals; :func:`units_table` gives what the printed numbers are and the
  physically correct velocities at 20 deg/s per joint; :func:`table2` does all of it.

The units finding, in short: Table 2 is J(theta) times the joint-rate *number* 20 for every
joint (rate in deg/s, never converted to rad/s), with lengths in mm. For the angular rows
(unitless Jacobian entries) that is right: the printed angular values are correct deg/s
(0.016 x 10^3 deg/s = 16 deg/s). For the linear rows (mm per rad) it is not: the printed
linear values are the velocities for 20 *rad/s*, 180/pi = 57.3 times the correct ones; at
20 deg/s = 0.349 rad/s the correct value is printed x 10^3 x pi/180 mm/s (case 1: v_z = 0.230
m/s, not 13.178 m/s).

Example:
    >>> cases = recovered_cases()           # (4, 5) rad, theta5 = pi/2
    >>> pred = table2_model(cases, INTERPRETATIONS["rate_number"])
    >>> bool(np.all(np.abs(pred - TABLE2_PRINTED) <= PRINT_PRECISION))
    True
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from ..kinematics import dh
from ..kinematics.model import Arm
from .data import (
    JOINT_RATE_DEG_S,
    JOINT_RATE_RAD_S,
    PRINT_PRECISION,
    TABLE2_COLUMNS,
    TABLE2_PRINTED,
    THETA5_DEG,
    recovered_cases,
    table1_geometry,
)

log = logging.getLogger(__name__)

# ------------------------------------------------------------------------------------------
# Table 2: interpretations of the units and the model of the printed numbers
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Interpretation:
    """A hypothesis of how Table 2 was computed.

    The printed row is ``(J_v(theta) qd * linear_scale, J_w(theta) qd * angular_scale)`` with
    ``J_v`` in m/rad and ``J_w`` unitless (the paper's Eq. 14), ``qd`` the joint-rate vector
    in the hypothesis' units.

    Attributes:
        key: Short name.
        description: What the hypothesis says, in words.
        qd: The joint-rate numbers multiplied into the Jacobian, ``(5,)``.
        linear_scale: Printed linear value per (m/rad x qd unit).
        angular_scale: Printed angular value per (1 x qd unit).
    """

    key: str
    description: str
    qd: tuple[float, ...]
    linear_scale: float
    angular_scale: float


#: The hypotheses that :func:`weigh_interpretations` weighs against the printed numbers.
INTERPRETATIONS: dict[str, Interpretation] = {
    "rate_number": Interpretation(
        "rate_number",
        "every joint at the number 20 (deg/s, not converted to rad/s) times J with lengths in mm: "
        "v [mm/s] = 20 J_v[mm], w [deg/s] = 20 J_w; printed = value / 10^3",
        (JOINT_RATE_DEG_S,) * 5,
        1.0,
        1.0 / 1e3,
    ),  # m/rad x 10^3 = mm/rad, then / 10^3 to print
    "rad_s": Interpretation(
        "rad_s",
        "every joint at 20 deg/s converted to 0.349 rad/s, lengths in mm: v [mm/s] = 0.349 J_v[mm], "
        "w converted back to deg/s; printed = value / 10^3 (the physically correct table)",
        (JOINT_RATE_RAD_S,) * 5,
        1.0,
        math.degrees(1.0) / 1e3,
    ),
    "joint5_held": Interpretation(
        "joint5_held",
        "as rate_number, but joint 5 held still (qd5 = 0), as in the trajectories where theta5 stays at 90 deg",
        (JOINT_RATE_DEG_S,) * 4 + (0.0,),
        1.0,
        1.0 / 1e3,
    ),
}


def table2_model(q: np.ndarray, interpretation: Interpretation, geometry: dh.PaperGeometry | None = None) -> np.ndarray:
    """The Table 2 row that configuration(s) ``q`` would print under ``interpretation``.

    Args:
        q: ``(..., 5)`` joint angles (rad).
        interpretation: How the numbers were computed (see :data:`INTERPRETATIONS`).
        geometry: The arm's lengths (default: Table 1).

    Returns:
        ``(..., 6)`` in Table 2's printed units (10^3 mm/s, 10^3 deg/s).
    """
    g = geometry if geometry is not None else table1_geometry()
    twist = np.einsum("...ij,j->...i", dh.paper_jacobian(q, g), np.asarray(interpretation.qd))
    out = np.empty_like(twist)
    out[..., :3] = twist[..., :3] * interpretation.linear_scale
    out[..., 3:] = twist[..., 3:] * interpretation.angular_scale
    return out


# ------------------------------------------------------------------------------------------
# Recovering the cases
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Branch:
    """One local least-squares solution for one case.

    Attributes:
        q: Joint angles (rad), theta5 = pi/2, each angle moved into its joint range by whole
            turns where that is possible, otherwise wrapped to (-pi, pi].
        residual: Model minus printed value, ``(6,)`` (printed units).
        within_limits: Whether every angle is inside the arm's joint limits.
    """

    q: np.ndarray
    residual: np.ndarray
    within_limits: bool

    @property
    def residual_ratio(self) -> np.ndarray:
        """|residual| / :data:`PRINT_PRECISION`, ``(6,)``: at most 1 means the print is matched."""
        return np.abs(self.residual) / PRINT_PRECISION

    @property
    def fits(self) -> bool:
        """Whether every printed value is reproduced within its rounding (ratio <= 1)."""
        return bool(np.all(self.residual_ratio <= 1.0 + 1e-9))

    def as_dict(self) -> dict:
        return {
            "q_deg": np.degrees(self.q),
            "residual_printed": self.residual,
            "residual_over_precision": self.residual_ratio,
            "fits": self.fits,
            "within_limits": self.within_limits,
        }


@dataclass(frozen=True)
class CaseRecovery:
    """Every branch found for one case of Table 2, best first (smallest squared residual)."""

    case: int
    printed: np.ndarray
    branches: tuple[Branch, ...]

    @property
    def best(self) -> Branch:
        """The best-fitting branch within the joint limits (or the best overall if none is)."""
        inside = [b for b in self.branches if b.within_limits]
        return inside[0] if inside else self.branches[0]

    def as_dict(self) -> dict:
        return {
            "case": self.case,
            "printed": self.printed,
            "best": self.best.as_dict(),
            "branches": [b.as_dict() for b in self.branches],
        }


def _into_limits(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Each angle moved by whole turns into [lower, upper] if possible, else wrapped to (-pi, pi]."""
    out = np.empty_like(q)
    for i, x in enumerate(q):
        w = math.remainder(float(x), 2 * math.pi)
        candidates = [w + k * 2 * math.pi for k in (-1, 0, 1)]
        inside = [c for c in candidates if lower[i] - 1e-9 <= c <= upper[i] + 1e-9]
        out[i] = inside[0] if inside else w
    return out


_FD_STEP = 1e-6  # rad, central differences of the Table 2 model (error ~1e-12 relative)


def recover_case(
    printed: np.ndarray,
    interpretation: Interpretation | None = None,
    starts: int = 32,
    seed: int = 0,
    arm: Arm | None = None,
    merge_deg: float = 0.5,
) -> tuple[Branch, ...]:
    """Joint angles theta1..theta4 that reproduce one printed row of Table 2 (theta5 = 90 deg).

    Solves min over theta1..theta4 of sum_k ((model_k(theta) - printed_k) / PRINT_PRECISION)^2
    with :func:`scipy.optimize.least_squares` from ``starts`` random starts over a full turn of
    every joint (so every branch, inside the limits or not, can be found), then merges
    solutions closer than ``merge_deg`` in every angle. Six equations, four unknowns: a good
    fit is a test of the interpretation.

    Args:
        printed: ``(6,)`` a Table 2 row (printed units).
        interpretation: Default ``INTERPRETATIONS["rate_number"]``.
        starts: Number of random starts.
        seed: Seed of the starts.
        arm: Gives the joint limits (default: the paper's arm).
        merge_deg: Solutions closer than this in every angle (deg) are one branch.

    Returns:
        The branches, best first.
    """
    from scipy.optimize import least_squares

    interp = interpretation if interpretation is not None else INTERPRETATIONS["rate_number"]
    arm = arm if arm is not None else Arm.default()
    printed = np.asarray(printed, dtype=float)
    theta5 = math.radians(THETA5_DEG)
    geometry = table1_geometry()

    def fun(x: np.ndarray) -> np.ndarray:
        q = np.append(x, theta5)
        return (table2_model(q, interp, geometry) - printed) / PRINT_PRECISION

    steps = np.zeros((8, 5))
    steps[:4, :4] = np.eye(4) * _FD_STEP
    steps[4:, :4] = -np.eye(4) * _FD_STEP

    def jac(x: np.ndarray) -> np.ndarray:  # central differences, all eight points in one call
        f = table2_model(np.append(x, theta5) + steps, interp, geometry)
        return ((f[:4] - f[4:]) / (2 * _FD_STEP * PRINT_PRECISION)).T

    rng = np.random.default_rng(seed)
    found: list[tuple[float, np.ndarray, bool]] = []
    for x0 in rng.uniform(-math.pi, math.pi, size=(starts, 4)):
        sol = least_squares(fun, x0, jac=jac, xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=60)
        q = _into_limits(np.r_[sol.x, theta5], arm.lower, arm.upper)
        found.append((float(sol.cost), q, sol.status > 0))
    if any(converged for *_, converged in found):  # a start that ran out of evaluations is no branch
        found = [f for f in found if f[2]]
    found.sort(key=lambda t: t[0])
    branches: list[Branch] = []
    for _cost, q, _converged in found:
        close = any(
            np.all(np.abs(np.degrees(np.remainder(q - b.q + math.pi, 2 * math.pi) - math.pi)) < merge_deg)
            for b in branches
        )
        if not close:
            residual = table2_model(q, interp, geometry) - printed
            inside = bool(arm.within_limits(q, tol=1e-9))
            branches.append(Branch(q=q, residual=residual, within_limits=inside))
    return tuple(branches)


def recover_cases(
    interpretation: Interpretation | None = None, starts: int = 32, seed: int = 0, arm: Arm | None = None
) -> list[CaseRecovery]:
    """:func:`recover_case` for the four rows of Table 2."""
    out = []
    for k, row in enumerate(TABLE2_PRINTED):
        log.info("recovering case %d from Table 2", k + 1)
        out.append(
            CaseRecovery(
                case=k + 1, printed=row.copy(), branches=recover_case(row, interpretation, starts, seed + k, arm)
            )
        )
    return out


@dataclass(frozen=True)
class InterpretationResult:
    """How well one interpretation reproduces Table 2 (best branch of every case).

    Attributes:
        interpretation: The hypothesis.
        max_ratio: Largest |residual| / PRINT_PRECISION of each case's best branch, ``(4,)``.
        fits: Whether all four cases are reproduced within printing precision.
    """

    interpretation: Interpretation
    max_ratio: np.ndarray
    fits: bool

    def as_dict(self) -> dict:
        return {
            "key": self.interpretation.key,
            "description": self.interpretation.description,
            "qd": self.interpretation.qd,
            "max_residual_over_precision": self.max_ratio,
            "fits": self.fits,
        }


def weigh_interpretations(
    starts: int = 16, seed: int = 0, arm: Arm | None = None, known: dict[str, list[CaseRecovery]] | None = None
) -> list[InterpretationResult]:
    """Fit Table 2 under every interpretation of :data:`INTERPRETATIONS`; which ones fit.

    Args:
        starts: Random starts per case.
        seed: Seed of the starts.
        arm: Gives the joint limits.
        known: Recoveries already computed, by interpretation key (not recomputed).
    """
    known = known or {}
    out = []
    for interp in INTERPRETATIONS.values():
        recoveries = known.get(interp.key) or recover_cases(interp, starts, seed, arm)
        ratios = np.array([min(float(np.max(b.residual_ratio)) for b in r.branches) for r in recoveries])
        out.append(InterpretationResult(interp, ratios, bool(np.all(ratios <= 1.0 + 1e-9))))
    return out


def estimate_joint_rate(q: np.ndarray, printed: np.ndarray) -> tuple[float, float]:
    """The common joint-rate number that best explains one row, fitted with theta1..theta4.

    Starting from ``q`` (rad), fits theta1..theta4 and one common rate ``r`` (multiplied into
    J with lengths in mm, printed / 10^3). Returns ``(r, cost)``; r near 20 says the rate was
    the number 20 (deg/s) used as it is.
    """
    from scipy.optimize import least_squares

    g = table1_geometry()
    theta5 = math.radians(THETA5_DEG)

    def fun(x: np.ndarray) -> np.ndarray:
        interp = Interpretation("free", "", (float(x[4]),) * 5, 1.0, 1e-3)
        return (table2_model(np.r_[x[:4], theta5], interp, g) - printed) / PRINT_PRECISION

    sol = least_squares(fun, np.r_[np.asarray(q)[:4], 10.0], xtol=1e-13, ftol=1e-13)
    return float(sol.x[4]), float(sol.cost)


@dataclass(frozen=True)
class CaseVelocities:
    """One case of Table 2 with every reading of its numbers.

    Attributes:
        case: 1..4.
        q: Recovered joint angles (rad).
        printed: The printed row (10^3 mm/s, 10^3 deg/s).
        linear_if_not_converted: v (m/s) the printed linear values stand for when 20 is a rate
            in rad/s, i.e. printed x 10^3 mm/s: ``(3,)``.
        angular_if_not_converted: w (rad/s) for the same reading (20 rad/s): ``(3,)``.
        linear: Physically correct v (m/s) at 20 deg/s = 0.349 rad/s per joint, ``(3,)``.
        angular: Physically correct w (rad/s) at 20 deg/s per joint, ``(3,)``.
    """

    case: int
    q: np.ndarray
    printed: np.ndarray
    linear_if_not_converted: np.ndarray
    angular_if_not_converted: np.ndarray
    linear: np.ndarray
    angular: np.ndarray

    @property
    def angular_deg_s(self) -> np.ndarray:
        """Physically correct w in deg/s (the printed angular values x 10^3 match these)."""
        return np.degrees(self.angular)

    def as_dict(self) -> dict:
        return {
            "case": self.case,
            "q_deg": np.degrees(self.q),
            "printed": self.printed,
            "linear_m_s_at_20_rad_s": self.linear_if_not_converted,
            "angular_rad_s_at_20_rad_s": self.angular_if_not_converted,
            "linear_m_s": self.linear,
            "angular_rad_s": self.angular,
            "angular_deg_s": self.angular_deg_s,
        }


def units_table(cases: np.ndarray | None = None, arm: Arm | None = None) -> list[CaseVelocities]:
    """Table 2 recomputed with Pinocchio at the recovered angles, in every reading.

    The tool twist is Pinocchio's ``world_aligned`` Jacobian (the paper's Eq. 14) times the
    joint rates: 20 rad/s per joint (the printed linear numbers' meaning) and 20 deg/s =
    0.349 rad/s per joint (the physically correct table).
    """
    arm = arm if arm is not None else Arm.default()
    cases = recovered_cases() if cases is None else np.asarray(cases, dtype=float)
    out = []
    for k, q in enumerate(cases):
        as_rad = arm.velocity(q, np.full(5, JOINT_RATE_DEG_S))
        ok = arm.velocity(q, np.full(5, JOINT_RATE_RAD_S))
        out.append(
            CaseVelocities(k + 1, q, TABLE2_PRINTED[k].copy(), as_rad.linear, as_rad.angular, ok.linear, ok.angular)
        )
    return out


@dataclass
class Table2Report:
    """Everything ``arm5 paper table2`` shows."""

    recoveries: list[CaseRecovery]
    interpretations: list[InterpretationResult]
    rates: list[float]
    velocities: list[CaseVelocities] = field(default_factory=list)

    def as_dict(self) -> dict:
        return {
            "columns": TABLE2_COLUMNS,
            "printed_units": {"linear": "10^3 mm/s", "angular": "10^3 deg/s"},
            "print_precision": PRINT_PRECISION,
            "theta5_deg": THETA5_DEG,
            "joint_rate_deg_s": JOINT_RATE_DEG_S,
            "cases": [r.as_dict() for r in self.recoveries],
            "interpretations": [i.as_dict() for i in self.interpretations],
            "estimated_joint_rate": self.rates,
            "velocities": [v.as_dict() for v in self.velocities],
        }


def table2(starts: int = 32, seed: int = 0, arm: Arm | None = None) -> Table2Report:
    """Recover the cases, weigh the interpretations, estimate the rate, recompute the velocities."""
    arm = arm if arm is not None else Arm.default()
    rec = recover_cases(None, starts, seed, arm)
    interps = weigh_interpretations(max(8, starts // 2), seed, arm, known={"rate_number": rec})
    rates = [estimate_joint_rate(r.best.q, r.printed)[0] for r in rec]
    cases = np.stack([r.best.q for r in rec])
    return Table2Report(rec, interps, rates, units_table(cases, arm))
