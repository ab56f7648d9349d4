"""The paper's conclusions (Sections 6 and 7), each checked with the Pinocchio model.

:func:`conclusions` returns one :class:`Claim` per statement: the Section 6 claims about the
largest velocity components at the four recovered cases (at 20 deg/s per joint), and the
Section 7 independence claims, checked as properties over random configurations by
:func:`arm5_pin.kinematics.crosscheck.check_conclusions` and again at the four cases with a
changed description. Entries with ``note=True`` are context the numbers add, not claims.

Example:
    >>> claims = conclusions(samples=50)
    >>> all(c.holds for c in claims), sum(c.note for c in claims)
    (True, 2)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..description.params import ArmParams, DHRow
from ..kinematics import crosscheck, dh
from ..kinematics.model import Arm
from .data import JOINT_RATE_RAD_S, PRINT_PRECISION, TABLE2_PRINTED, recovered_cases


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


@dataclass(frozen=True)
class CaseTwists:
    """The four recovered cases and the tool twist there at 20 deg/s per joint (m/s, rad/s)."""

    arm: Arm
    q: np.ndarray  # (4, 5) rad
    v: np.ndarray  # (4, 3) m/s
    w: np.ndarray  # (4, 3) rad/s

    @classmethod
    def of(cls, arm: Arm) -> CaseTwists:
        q = recovered_cases()
        twists = [arm.velocity(qk, _rates(arm)) for qk in q]
        return cls(arm, q, np.stack([t.linear for t in twists]), np.stack([t.angular for t in twists]))

    def twist_change(self, other: Arm, rows: slice, q_other: np.ndarray | None = None) -> float:
        """Largest change of the twist rows ``rows`` at the cases on ``other`` (at ``q_other``)."""
        qo = self.q if q_other is None else q_other
        rates = _rates(self.arm)
        change = other.jacobian(qo)[:, rows] @ rates - self.arm.jacobian(self.q)[:, rows] @ rates
        return float(np.max(np.abs(change)))


def conclusions(samples: int = 500, seed: int = 0, arm: Arm | None = None, tolerance: float = 1e-12) -> list[Claim]:
    """The paper's conclusions (Sections 6 and 7), each checked.

    Case claims use the recovered cases and Pinocchio at 20 deg/s per joint; the independence
    claims are checked as properties over ``samples`` random configurations by
    :mod:`arm5_pin.kinematics.crosscheck` and, in addition, at the four cases. Entries with
    ``note=True`` are context the numbers add, not claims of the paper. Needs an arm with the
    paper's structure (:meth:`dh.PaperGeometry.from_params`).
    """
    arm = arm if arm is not None else Arm.default()
    cases = CaseTwists.of(arm)
    general = _general_properties(arm, samples, seed)
    return [
        z_is_highest(cases),
        z_over_the_joint_range(arm, samples * 20, seed),
        angular_is_highest_in_y(cases),
        wz_is_constant(cases),
        linear_against_angular(cases),
        independent_of_d1(cases, general, samples, tolerance),
        linear_independent_of_theta5(cases, general, samples, tolerance),
        angular_independent_of_lengths(cases, general, samples, tolerance),
    ]


# -- Section 6: the largest components at the cases ----------------------------------------


def z_is_highest(cases: CaseTwists) -> Claim:
    """ "The highest linear velocity is in the z-direction", in the print and recomputed."""
    printed_z = np.argmax(np.abs(TABLE2_PRINTED[:, :3]), axis=1)
    computed_z = np.argmax(np.abs(cases.v), axis=1)
    n_z = int(np.sum((printed_z == 2) & (computed_z == 2)))
    v_z = cases.v[:, 2]
    return Claim(
        "the highest linear velocity is in the z-direction (every case)",
        n_z == 4,
        f"|v_z| is the largest linear component in {n_z} of 4 cases (printed and recomputed); "
        f"largest: case {int(np.argmax(v_z)) + 1}, v_z = {np.max(v_z):.4f} m/s at 20 deg/s "
        f"(printed {np.max(TABLE2_PRINTED[:, 2]):.3f} x 10^3 mm/s)",
        "paper.conclusions.z_is_highest: argmax |v| over the recovered cases, Arm.velocity",
        float(n_z),
    )


def z_over_the_joint_range(arm: Arm, n: int, seed: int) -> Claim:
    """A note: how often z dominates over random in-limit configurations (all rates equal)."""
    frac = z_dominant_fraction(arm, n, seed)
    return Claim(
        "z dominance over the whole joint range",
        True,
        f"with every joint at the same rate, |v_z| is the largest component in {100 * frac:.1f}% of "
        f"{n} random configurations within the limits: a property of these cases, not of the arm",
        "paper.conclusions.z_dominant_fraction",
        frac,
        note=True,
    )


def angular_is_highest_in_y(cases: CaseTwists) -> Claim:
    """ "The angular velocity is highest in the y-direction, the maximum 0.063 x 10^3 deg/s"."""
    flat = int(np.argmax(np.abs(TABLE2_PRINTED[:, 3:])))
    ang_case, ang_axis = divmod(flat, 3)
    ang_value = float(TABLE2_PRINTED[ang_case, 3 + ang_axis])
    per_case = ["xyz"[int(k)] for k in np.argmax(np.abs(cases.w), axis=1)]
    return Claim(
        "the angular velocity is highest in the y-direction, the maximum 0.063 x 10^3 deg/s",
        ang_axis == 1 and abs(abs(ang_value) - 0.063) < 1e-12,
        f"the largest printed angular component is w_{'xyz'[ang_axis]} of case {ang_case + 1} "
        f"({ang_value:.3f} x 10^3 deg/s; recomputed {np.degrees(cases.w[ang_case, ang_axis]):.2f} deg/s); per case "
        f"the largest recomputed component is w_{', w_'.join(per_case)} (the print of case 3 ties w_x and "
        f"w_y at 0.045): y is the largest in {per_case.count('y')} of 4 cases, so the claim holds for the "
        f"maximum, not for every case",
        "paper.conclusions.angular_is_highest_in_y: argmax |w| over Table 2 and over the recovered cases",
        abs(ang_value),
    )


def wz_is_constant(cases: CaseTwists) -> Claim:
    """ "w_z = 0.016 x 10^3 deg/s in every case", and what it says about theta2 + theta3 + theta4."""
    wz = np.degrees(cases.w[:, 2])
    return Claim(
        "w_z = 0.016 x 10^3 deg/s in every case",
        bool(np.all(np.abs(wz / 1e3 - 0.016) <= PRINT_PRECISION)),
        "w_z = qd1 - cos(theta2 + theta3 + theta4) qd5 = 20 (1 - c234) deg/s: recomputed "
        + ", ".join(f"{x:.2f}" for x in wz)
        + " deg/s, so theta2 + theta3 + theta4 = "
        + ", ".join(f"{x:.1f}" for x in np.degrees(cases.q[:, 1:4].sum(axis=1)))
        + " deg",
        "paper.conclusions.wz_is_constant: Arm.velocity at the recovered cases",
        float(np.max(np.abs(wz / 1e3 - 0.016))),
    )


def linear_against_angular(cases: CaseTwists) -> Claim:
    """A note on "the linear velocity has more effect than the angular velocity": the units."""
    speed = np.linalg.norm(cases.v, axis=1)
    spin = np.linalg.norm(cases.w, axis=1)
    return Claim(
        "the linear velocity has more effect on the end-effector velocity than the angular velocity",
        True,
        f"a comparison of mm/s with deg/s, which the units do not allow: |v| = "
        f"{speed.min():.3f}..{speed.max():.3f} m/s and |w| = {spin.min():.3f}..{spin.max():.3f} rad/s, so a "
        f"point {np.mean(speed / spin):.2f} m from the tool centre moves as fast through the rotation as "
        f"through the translation",
        "paper.conclusions.linear_against_angular: |v| and |w| at the recovered cases",
        float(np.mean(speed / spin)),
        note=True,
    )


# -- Section 7: independence, as properties (crosscheck) and at the cases -------------------


def independent_of_d1(cases: CaseTwists, general: dict, samples: int, tolerance: float) -> Claim:
    """ "The end-effector velocity does not depend on the length of the first link (d1)"."""
    c_general = general["velocity does not depend on d1 (Jacobian change when d1 changes)"]
    diff = cases.twist_change(Arm(_with_lengths(cases.arm.params, d1=2.5)), slice(0, 6))
    return Claim(
        "the end-effector velocity does not depend on the length of the first link (d1)",
        c_general.error <= tolerance and diff <= tolerance,
        f"largest Jacobian change with d1 x 2.5: {c_general.error:.1e} over {samples} random configurations, "
        f"twist change at the four cases {diff:.1e} (m/s, rad/s)",
        "crosscheck.check_conclusions + paper.conclusions.independent_of_d1 (Arm with d1 changed)",
        max(c_general.error, diff),
    )


def linear_independent_of_theta5(cases: CaseTwists, general: dict, samples: int, tolerance: float) -> Claim:
    """ "The linear velocity does not depend on the fifth joint angle"."""
    c_general = general["linear velocity does not depend on theta5"]
    q5 = cases.q.copy()
    q5[:, 4] = np.radians([0.0, 45.0, 135.0, 180.0])
    diff = cases.twist_change(cases.arm, slice(0, 3), q5)
    return Claim(
        "the linear velocity does not depend on the fifth joint angle",
        c_general.error <= tolerance and diff <= tolerance,
        f"largest linear-Jacobian change with theta5 redrawn: {c_general.error:.1e} m/rad over {samples} "
        f"configurations; at the four cases with theta5 = 0, 45, 135, 180 deg: {diff:.1e} m/s",
        "crosscheck.check_conclusions + paper.conclusions.linear_independent_of_theta5 (theta5 changed)",
        max(c_general.error, diff),
    )


def angular_independent_of_lengths(cases: CaseTwists, general: dict, samples: int, tolerance: float) -> Claim:
    """ "The angular velocity does not depend on the lengths of the second, third and fifth links"."""
    c_general = general["angular velocity does not depend on link lengths"]
    lengths_arm = Arm(_with_lengths(cases.arm.params, a2=1.7, a3=0.6, d5=1.3))
    diff = cases.twist_change(lengths_arm, slice(3, 6))
    control = cases.twist_change(lengths_arm, slice(0, 3))
    return Claim(
        "the angular velocity does not depend on the lengths of the second, third and fifth links",
        c_general.error <= tolerance and diff <= tolerance,
        f"largest angular-Jacobian change with every length changed: {c_general.error:.1e} over {samples} "
        f"configurations; at the four cases with a2 x 1.7, a3 x 0.6, d5 x 1.3: {diff:.1e} rad/s "
        f"(the linear velocity changes by {control:.3f} m/s: the check can see a change)",
        "crosscheck.check_conclusions + paper.conclusions.angular_independent_of_lengths (a2, a3, d5 changed)",
        max(c_general.error, diff),
    )


# -- helpers ---------------------------------------------------------------------------------


def z_dominant_fraction(arm: Arm, n: int, seed: int) -> float:
    """Fraction of random in-limit configurations where |v_z| is the largest component of
    J_v(q) (1, 1, 1, 1, 1) (closed-form Jacobian, batched)."""
    q = arm.random_configuration(n, np.random.default_rng(seed))
    g = dh.PaperGeometry.from_params(arm.params)
    v = dh.paper_jacobian(q, g)[..., :3, :].sum(axis=-1)
    return float(np.mean(np.argmax(np.abs(v), axis=-1) == 2))


def _rates(arm: Arm) -> np.ndarray:
    """20 deg/s (in rad/s) for every joint."""
    return np.full(arm.nq, JOINT_RATE_RAD_S)


def _general_properties(arm: Arm, samples: int, seed: int) -> dict[str, crosscheck.Comparison]:
    """The Section 7 properties over ``samples`` random configurations, by comparison name."""
    Q = np.random.default_rng(seed).uniform(-math.pi, math.pi, size=(samples, arm.nq))
    report = crosscheck.CheckReport(samples=samples, seed=seed)
    crosscheck.check_conclusions(arm, Q, arm.jacobian(Q), report)
    return {c.name: c for c in report.comparisons}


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
