"""The paper's data (Table 1, Table 2) and its reproduction with the Pinocchio model.

This module is one of the edges where the paper's own units appear, and every name says
which: Table 1 is kept in mm and degrees as printed, Table 2 in its printed units (linear
velocity in units of 10^3 mm/s, angular velocity in units of 10^3 deg/s). Everything computed
here is SI (m, rad, s) unless the name ends in ``_mm``, ``_deg`` or ``_printed``.

What is reproduced:

* :func:`equations` — Table 1's arm in Pinocchio against the paper's hand-derived entries
  m11..m34 of A_5^0 and the Jacobian columns J11..J15 of Eq. 14, entry by entry, as the
  largest difference over many configurations.
* :func:`recover_cases` — the four cases' joint angles, which the paper shows only in a
  figure, recovered from Table 2 by nonlinear least squares (theta5 = 90 deg as stated), with
  every branch found from many starts; :func:`weigh_interpretations` settles the units
  question from the residuals; :func:`units_table` gives what the printed numbers are and the
  physically correct velocities at 20 deg/s per joint.
* :func:`conclusions` — the paper's Section 6/7 claims checked one by one.

The units finding, in short: Table 2 is J(theta) times the joint-rate *number* 20 for every
joint (rate in deg/s, never converted to rad/s), with lengths in mm. For the angular rows
(unitless Jacobian entries) that is right: the printed angular values are correct deg/s
(0.016 x 10^3 deg/s = 16 deg/s). For the linear rows (mm per rad) it is not: the printed
linear values are the velocities for 20 *rad/s*, 180/pi = 57.3 times the correct ones; at
20 deg/s = 0.349 rad/s the correct value is printed x 10^3 x pi/180 mm/s (case 1: v_z = 0.230
m/s, not 13.178 m/s).

Example:
    >>> cases = recovered_cases()           # (4, 5) rad, theta5 = pi/2
    >>> np.round(np.degrees(cases[0]), 1)
    array([ 36. ,  70. , -45.1,  54. ,  90. ])
    >>> pred = table2_model(cases, INTERPRETATIONS["rate_number"])
    >>> bool(np.all(np.abs(pred - TABLE2_PRINTED) <= PRINT_PRECISION))
    True
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field

import numpy as np

from ..description.params import ArmParams, DHRow
from ..kinematics import crosscheck, dh
from ..kinematics.model import Arm

log = logging.getLogger(__name__)

# ------------------------------------------------------------------------------------------
# The paper's data, as printed
# ------------------------------------------------------------------------------------------

#: Table 1 as printed: (link, a_i [mm], alpha_i [deg], d_i [mm]); theta_i is the joint variable.
TABLE1_MM_DEG: tuple[tuple[int, float, float, float], ...] = (
    (1, 0.0, 90.0, 105.0),
    (2, 105.0, 0.0, 0.0),
    (3, 100.0, 0.0, 0.0),
    (4, 0.0, 90.0, 0.0),
    (5, 0.0, 0.0, 150.0),
)

#: Columns of Table 2.
TABLE2_COLUMNS = ("vx", "vy", "vz", "wx", "wy", "wz")

#: Table 2 as printed: rows = cases 1..4; columns vx, vy, vz in units of 10^3 mm/s and
#: wx, wy, wz in units of 10^3 deg/s (the paper's headers).
TABLE2_PRINTED = np.array(
    [
        [-4.793, 3.286, 13.178, 0.051, -0.037, 0.016],
        [0.625, -5.082, 12.429, -0.003, 0.063, 0.016],
        [-4.004, 3.517, 12.618, 0.045, -0.045, 0.016],
        [-3.131, 3.890, 12.252, 0.035, -0.053, 0.016],
    ]
)
TABLE2_PRINTED.flags.writeable = False

#: Half a unit of the last printed digit (printed units): the largest rounding error.
PRINT_PRECISION = 0.0005

#: The joint velocity the paper states for Table 2 (deg/s), for every joint.
JOINT_RATE_DEG_S = 20.0

#: theta5 in every case (deg): "the fifth joint of the robotic arm was constant (90 deg)".
THETA5_DEG = 90.0

#: The four cases' joint angles recovered from Table 2 by :func:`recover_cases` (deg,
#: theta1..theta5), rounded to 0.001 deg. A test recomputes them.
RECOVERED_CASES_DEG = np.array(
    [
        [35.974, 70.045, -45.072, 54.048, 90.0],
        [164.636, 90.581, -65.944, 53.708, 90.0],
        [26.892, 84.179, -58.285, 52.207, 90.0],
        [15.335, 94.281, -68.445, 52.325, 90.0],
    ]
)
RECOVERED_CASES_DEG.flags.writeable = False


def table1_geometry() -> dh.PaperGeometry:
    """Table 1's free lengths converted to SI (m): d1, a2, a3, d5."""
    rows = {link: (a, d) for link, a, _alpha, d in TABLE1_MM_DEG}
    return dh.PaperGeometry(d1=rows[1][1] / 1e3, a2=rows[2][0] / 1e3, a3=rows[3][0] / 1e3, d5=rows[5][1] / 1e3)


def table1_dh_table() -> np.ndarray:
    """Table 1 as an ``(5, 4)`` SI DH table ``(a [m], alpha [rad], d [m], theta_offset [rad])``."""
    return np.array([[a / 1e3, math.radians(alpha), d / 1e3, 0.0] for _l, a, alpha, d in TABLE1_MM_DEG])


def recovered_cases() -> np.ndarray:
    """The four cases of Table 2 as joint angles, ``(4, 5)`` rad (theta5 = pi/2).

    These are the start/goal configurations behind the paper's Figures 3 and 4; see
    :data:`RECOVERED_CASES_DEG` and :func:`recover_cases`.
    """
    return np.radians(RECOVERED_CASES_DEG)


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


_RAD_S = math.radians(JOINT_RATE_DEG_S)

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
        (_RAD_S,) * 5,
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
        ok = arm.velocity(q, np.full(5, _RAD_S))
        out.append(
            CaseVelocities(k + 1, q, TABLE2_PRINTED[k].copy(), as_rad.linear, as_rad.angular, ok.linear, ok.angular)
        )
    return out


# ------------------------------------------------------------------------------------------
# Table 1 and the hand-derived equations against Pinocchio, entry by entry
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EntryDifference:
    """Largest |Pinocchio - paper| of one entry over all sampled configurations."""

    name: str
    error: float
    unit: str

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def equations(samples: int = 2000, seed: int = 0, arm: Arm | None = None) -> list[EntryDifference]:
    """Each entry m11..m34 of A_5^0 and each Jacobian column J11..J15 (and the angular columns
    z0..z4) of the paper against Pinocchio, over ``samples`` random configurations (a full turn
    of every joint; the equations hold everywhere).

    Units: m for m14, m24, m34 and the linear columns (m/rad), 1 for the rotation entries and
    the angular columns.
    """
    arm = arm if arm is not None else Arm(_table1_params())
    g = dh.PaperGeometry.from_params(arm.params)
    Q = np.random.default_rng(seed).uniform(-math.pi, math.pi, size=(samples, 5))
    T_pin = arm.fk(Q)
    T_paper = dh.paper_fk(Q, g)
    out = []
    for i in range(3):
        for j in range(4):
            err = float(np.max(np.abs(T_pin[:, i, j] - T_paper[:, i, j])))
            out.append(EntryDifference(f"m{i + 1}{j + 1}", err, "m" if j == 3 else "1"))
    J_pin = arm.jacobian(Q, "world_aligned")
    J_paper = dh.paper_jacobian(Q, g)
    for k in range(5):
        out.append(
            EntryDifference(
                f"J1{k + 1} (linear column {k + 1}, z{k} x (o5 - o{k}))",
                float(np.max(np.abs(J_pin[:, :3, k] - J_paper[:, :3, k]))),
                "m/rad",
            )
        )
    for k in range(5):
        out.append(
            EntryDifference(
                f"angular column {k + 1} (z{k})", float(np.max(np.abs(J_pin[:, 3:, k] - J_paper[:, 3:, k]))), "1"
            )
        )
    return out


def _table1_params() -> ArmParams:
    """The default description with its DH rows set from :data:`TABLE1_MM_DEG` (they agree)."""
    base = ArmParams.default()
    table = table1_dh_table()
    joints = tuple(
        dataclasses.replace(j, dh=dataclasses.replace(j.dh, a=float(r[0]), alpha=float(r[1]), d=float(r[2])))
        for j, r in zip(base.joints, table, strict=True)
    )
    return dataclasses.replace(base, joints=joints)


# ------------------------------------------------------------------------------------------
# The paper's conclusions
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and what the numbers say.

    Attributes:
        claim: The paper's statement (paraphrased closely).
        holds: Whether the check passes.
        detail: What was measured, in words and numbers.
        check: The code that checks it.
        value: The measured quantity (a largest difference, a count, ...).
        note: ``True`` for context the numbers add, which is not a claim of the paper (its
            ``holds`` says only that it was measured).
    """

    claim: str
    holds: bool
    detail: str
    check: str
    value: float = float("nan")
    note: bool = False

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def _with_lengths(params: ArmParams, **scale: float) -> ArmParams:
    """A copy of the description with d1/a2/a3/d5 multiplied by the given factors."""
    where = {0: "d1", 1: "a2", 2: "a3", 4: "d5"}
    attr = {"d1": "d", "a2": "a", "a3": "a", "d5": "d"}

    def change(i: int, row: DHRow) -> DHRow:
        key = where.get(i)
        if key not in scale:
            return row
        return dataclasses.replace(row, **{attr[key]: getattr(row, attr[key]) * scale[key]})

    return params.with_dh(change)


def conclusions(samples: int = 500, seed: int = 0, arm: Arm | None = None, tolerance: float = 1e-12) -> list[Claim]:
    """The paper's conclusions (Sections 6 and 7), each checked.

    Case claims use the recovered cases and Pinocchio at 20 deg/s per joint; the independence
    claims are checked as properties over ``samples`` random configurations by
    :mod:`arm5_pin.kinematics.crosscheck` and, in addition, at the four cases. Entries with
    ``note=True`` are context the numbers add, not claims of the paper. Needs an arm with the
    paper's structure (:meth:`dh.PaperGeometry.from_params`).
    """
    arm = arm if arm is not None else Arm.default()
    cases = recovered_cases()
    rates = np.full(5, _RAD_S)
    claims: list[Claim] = []

    # -- Section 6: the largest components -----------------------------------------------
    v = np.stack([arm.velocity(q, rates).linear for q in cases])
    w = np.stack([arm.velocity(q, rates).angular for q in cases])
    printed_z = np.argmax(np.abs(TABLE2_PRINTED[:, :3]), axis=1)
    computed_z = np.argmax(np.abs(v), axis=1)
    n_z = int(np.sum((printed_z == 2) & (computed_z == 2)))
    claims.append(
        Claim(
            "the highest linear velocity is in the z-direction (every case)",
            n_z == 4,
            f"|v_z| is the largest linear component in {n_z} of 4 cases (printed and recomputed); "
            f"largest: case {int(np.argmax(v[:, 2])) + 1}, v_z = {np.max(v[:, 2]):.4f} m/s at 20 deg/s "
            f"(printed {np.max(TABLE2_PRINTED[:, 2]):.3f} x 10^3 mm/s)",
            "paper.conclusions: argmax |v| over the recovered cases, Arm.velocity",
            float(n_z),
        )
    )
    frac = _z_dominant_fraction(arm, samples * 20, seed)
    claims.append(
        Claim(
            "z dominance over the whole joint range",
            True,
            f"with every joint at the same rate, |v_z| is the largest component in {100 * frac:.1f}% of "
            f"{samples * 20} random configurations within the limits: a property of these cases, not of the arm",
            "paper._z_dominant_fraction",
            frac,
            note=True,
        )
    )
    flat = int(np.argmax(np.abs(TABLE2_PRINTED[:, 3:])))
    ang_case, ang_axis = divmod(flat, 3)
    ang_value = float(TABLE2_PRINTED[ang_case, 3 + ang_axis])
    per_case = ["xyz"[int(k)] for k in np.argmax(np.abs(w), axis=1)]
    claims.append(
        Claim(
            "the angular velocity is highest in the y-direction, the maximum 0.063 x 10^3 deg/s",
            ang_axis == 1 and abs(abs(ang_value) - 0.063) < 1e-12,
            f"the largest printed angular component is w_{'xyz'[ang_axis]} of case {ang_case + 1} "
            f"({ang_value:.3f} x 10^3 deg/s; recomputed {np.degrees(w[ang_case, ang_axis]):.2f} deg/s); per case "
            f"the largest recomputed component is w_{', w_'.join(per_case)} (the print of case 3 ties w_x and "
            f"w_y at 0.045): y is the largest in {per_case.count('y')} of 4 cases, so the claim holds for the "
            f"maximum, not for every case",
            "paper.conclusions: argmax |w| over Table 2 and over the recovered cases",
            abs(ang_value),
        )
    )
    wz = np.degrees(w[:, 2])
    claims.append(
        Claim(
            "w_z = 0.016 x 10^3 deg/s in every case",
            bool(np.all(np.abs(wz / 1e3 - 0.016) <= PRINT_PRECISION)),
            "w_z = qd1 - cos(theta2 + theta3 + theta4) qd5 = 20 (1 - c234) deg/s: recomputed "
            + ", ".join(f"{x:.2f}" for x in wz)
            + " deg/s, so theta2 + theta3 + theta4 = "
            + ", ".join(f"{x:.1f}" for x in np.degrees(cases[:, 1:4].sum(axis=1)))
            + " deg",
            "paper.conclusions: Arm.velocity at the recovered cases",
            float(np.max(np.abs(wz / 1e3 - 0.016))),
        )
    )

    speed = np.linalg.norm(v, axis=1)
    spin = np.linalg.norm(w, axis=1)
    claims.append(
        Claim(
            "the linear velocity has more effect on the end-effector velocity than the angular velocity",
            True,
            f"a comparison of mm/s with deg/s, which the units do not allow: |v| = "
            f"{speed.min():.3f}..{speed.max():.3f} m/s and |w| = {spin.min():.3f}..{spin.max():.3f} rad/s, so a "
            f"point {np.mean(speed / spin):.2f} m from the tool centre moves as fast through the rotation as "
            f"through the translation",
            "paper.conclusions: |v| and |w| at the recovered cases",
            float(np.mean(speed / spin)),
            note=True,
        )
    )

    # -- Section 7: independence, as properties (crosscheck) and at the cases --------------
    Q = np.random.default_rng(seed).uniform(-math.pi, math.pi, size=(samples, 5))
    report = crosscheck.CheckReport(samples=samples, seed=seed)
    crosscheck.check_conclusions(arm, Q, arm.jacobian(Q), report)
    general = {c.name: c for c in report.comparisons}

    def case_diff(other: Arm, rows: slice, q_other: np.ndarray | None = None) -> float:
        qo = cases if q_other is None else q_other
        change = other.jacobian(qo)[:, rows] @ rates - arm.jacobian(cases)[:, rows] @ rates
        return float(np.max(np.abs(change)))

    d1_arm = Arm(_with_lengths(arm.params, d1=2.5))
    c_general = general["velocity does not depend on d1 (Jacobian change when d1 changes)"]
    diff = case_diff(d1_arm, slice(0, 6))
    claims.append(
        Claim(
            "the end-effector velocity does not depend on the length of the first link (d1)",
            c_general.error <= tolerance and diff <= tolerance,
            f"largest Jacobian change with d1 x 2.5: {c_general.error:.1e} over {samples} random configurations, "
            f"twist change at the four cases {diff:.1e} (m/s, rad/s)",
            "crosscheck.check_conclusions + paper.conclusions (Arm with d1 changed)",
            max(c_general.error, diff),
        )
    )

    c_general = general["linear velocity does not depend on theta5"]
    q5 = cases.copy()
    q5[:, 4] = np.radians([0.0, 45.0, 135.0, 180.0])
    diff = case_diff(arm, slice(0, 3), q5)
    claims.append(
        Claim(
            "the linear velocity does not depend on the fifth joint angle",
            c_general.error <= tolerance and diff <= tolerance,
            f"largest linear-Jacobian change with theta5 redrawn: {c_general.error:.1e} m/rad over {samples} "
            f"configurations; at the four cases with theta5 = 0, 45, 135, 180 deg: {diff:.1e} m/s",
            "crosscheck.check_conclusions + paper.conclusions (theta5 changed)",
            max(c_general.error, diff),
        )
    )

    c_general = general["angular velocity does not depend on link lengths"]
    lengths_arm = Arm(_with_lengths(arm.params, a2=1.7, a3=0.6, d5=1.3))
    diff = case_diff(lengths_arm, slice(3, 6))
    control = case_diff(lengths_arm, slice(0, 3))
    claims.append(
        Claim(
            "the angular velocity does not depend on the lengths of the second, third and fifth links",
            c_general.error <= tolerance and diff <= tolerance,
            f"largest angular-Jacobian change with every length changed: {c_general.error:.1e} over {samples} "
            f"configurations; at the four cases with a2 x 1.7, a3 x 0.6, d5 x 1.3: {diff:.1e} rad/s "
            f"(the linear velocity changes by {control:.3f} m/s: the check can see a change)",
            "crosscheck.check_conclusions + paper.conclusions (Arm with a2, a3, d5 changed)",
            max(c_general.error, diff),
        )
    )
    return claims


def _z_dominant_fraction(arm: Arm, n: int, seed: int) -> float:
    """Fraction of random in-limit configurations where |v_z| is the largest component of
    J_v(q) (1, 1, 1, 1, 1) (closed-form Jacobian, batched)."""
    q = arm.random_configuration(n, np.random.default_rng(seed))
    g = dh.PaperGeometry.from_params(arm.params)
    v = dh.paper_jacobian(q, g)[..., :3, :].sum(axis=-1)
    return float(np.mean(np.argmax(np.abs(v), axis=-1) == 2))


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
