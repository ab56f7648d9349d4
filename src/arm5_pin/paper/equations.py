"""Table 1 and the paper's hand-derived equations against Pinocchio, entry by entry.

:func:`equations` compares each entry m11..m34 of A_5^0 and each column of the Jacobian of
Eq. 14 with Pinocchio's, as the largest difference over many configurations.

Example:
    >>> worst = max(e.error for e in equations(samples=50))
    >>> worst < 1e-12
    True
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..kinematics import dh
from ..kinematics.model import Arm
from .data import table1_params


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
    arm = arm if arm is not None else Arm(table1_params())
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
