"""The paper's Figure 4: cubic joint trajectories of the four cases, with the quintic beside them.

The paper plans every joint with the cubic of Eqs. 32-34 (zero start and end velocity) and
concludes that its acceleration is discontinuous: the arm stands still (acceleration 0) before
the move, and the cubic starts with qdd(0) = 6 (qf - q0) / tf^2 and ends with
qdd(tf) = -6 (qf - q0) / tf^2. The quintic with zero boundary velocity and acceleration has no
such jump. This module plans both for the four cases and measures the jumps.

The paper does not print where the moves start or how long they take. Here each case is a
move from :data:`HOME_DEG` (the middle of every joint's range, theta5 = 90 deg as in all of
the paper's cases, so joint 5 stays still as the paper notes) to the case's configuration
recovered from Table 2 (:func:`arm5_pin.paper.data.recovered_cases`), in :data:`DURATION` seconds.

Example:
    >>> cases = figure4()
    >>> c = cases[0]
    >>> bool(np.allclose(c.cubic_metrics.start_acceleration_jump, c.expected_cubic_jump))
    True
    >>> float(np.abs(c.quintic_metrics.max_acceleration_jump).max()) < 1e-9
    True
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..trajectory import CubicProfile, Metrics, QuinticProfile, compute_metrics, plot_trajectory
from ..trajectory.piecewise import hold
from ..trajectory.sequence import concatenate
from .data import recovered_cases

#: Start of every move (deg): the middle of each joint's range, theta5 = 90 deg.
HOME_DEG = (90.0, 90.0, 0.0, 0.0, 90.0)
#: Duration of every move (s).
DURATION = 5.0
#: Standing still drawn before and after each move in the plots (s): makes the jumps visible.
REST = 0.5


@dataclass(frozen=True)
class Figure4Case:
    """One case of Figure 4: the cubic and the quintic move and what they measure.

    Attributes:
        case: Case number, 1..4.
        q0, qf: Start and end configurations (rad).
        cubic, quintic: The two trajectories.
        cubic_metrics, quintic_metrics: Their peaks and acceleration jumps (rad/s^2 ...).
        expected_cubic_jump: 6 (qf - q0) / tf^2 per joint (rad/s^2), the paper's Eq. 34 at t = 0.
    """

    case: int
    q0: np.ndarray
    qf: np.ndarray
    cubic: CubicProfile
    quintic: QuinticProfile
    cubic_metrics: Metrics
    quintic_metrics: Metrics
    expected_cubic_jump: np.ndarray


def figure4(duration: float = DURATION, home_deg: tuple[float, ...] = HOME_DEG) -> list[Figure4Case]:
    """Plan the four cases' cubic and quintic moves from ``home_deg`` (deg) in ``duration`` (s)."""
    q0 = np.radians(np.asarray(home_deg, dtype=float))
    out = []
    for k, qf in enumerate(recovered_cases(), start=1):
        cubic = CubicProfile(q0, qf, duration)
        quintic = QuinticProfile(q0, qf, duration)
        out.append(
            Figure4Case(
                case=k,
                q0=q0,
                qf=qf,
                cubic=cubic,
                quintic=quintic,
                cubic_metrics=compute_metrics(cubic),
                quintic_metrics=compute_metrics(quintic),
                expected_cubic_jump=6.0 * (qf - q0) / duration**2,
            )
        )
    return out


def plot_figure4(cases: list[Figure4Case], out_dir: str | Path, rest: float = REST) -> list[Path]:
    """Write ``figure4_case<k>_cubic.png`` and ``..._quintic.png`` (degrees, like the paper).

    Each plot shows ``rest`` seconds of standing still before and after the move, so that the
    cubic's acceleration steps at the start and the end are drawn as the vertical jumps they are.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for c in cases:
        for name, traj in (("cubic", c.cubic), ("quintic", c.quintic)):
            path = out / f"figure4_case{c.case}_{name}.png"
            shown = concatenate(hold(c.q0, rest), traj, hold(c.qf, rest))
            plot_trajectory(
                shown, path, deg=True, title=f"Case {c.case}: {name} trajectory (at rest {rest:g} s before and after)"
            )
            paths.append(path)
    return paths
