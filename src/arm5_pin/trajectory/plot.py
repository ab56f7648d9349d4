"""Plots of trajectories: angle, velocity and acceleration against time (the paper's Figure 4).

Matplotlib is imported here only, when a plot is asked for, and without pyplot: figures are
drawn on the Agg canvas, so no display is needed (a Jupyter notebook shows the returned
figure).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .io import resample_times

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure


def plot_trajectory(
    traj: Any,
    path: str | Path | None = None,
    deg: bool = False,
    rate_hz: float = 500.0,
    joint_names: Sequence[str] | None = None,
    title: str | None = None,
) -> Figure:
    """Three stacked axes, angle / velocity / acceleration against time, one line per joint.

    Args:
        traj: Any trajectory (``duration``, ``n_joints``, ``sample``).
        path: Write the figure there (PNG, or any format matplotlib knows by the suffix).
        deg: Label and plot in degrees (deg, deg/s, deg/s^2) instead of rad.
        rate_hz: Sample rate of the curves (Hz); the trajectory's breakpoints are added, so
            jumps in the acceleration are drawn as vertical steps.
        joint_names: Legend labels (default ``joint1``..).
        title: Figure title.

    Returns:
        The matplotlib ``Figure``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    t = resample_times(traj.duration, rate_hz)
    bp = np.asarray(traj.breakpoints(), dtype=float)
    if hasattr(traj, "sample_one_sided"):
        # left value, samples, right value at every breakpoint: steps are drawn vertical
        tl, tr = traj.sample_one_sided(bp, "left"), traj.sample_one_sided(bp, "right")
        s = traj.sample(t)
        tt = np.concatenate([t, bp, bp])
        keys = np.concatenate([np.ones(t.size), np.zeros(bp.size), 2 * np.ones(bp.size)])
        order = np.lexsort((keys, tt))
        tt = tt[order]
        data = [np.concatenate([getattr(s, f), getattr(tl, f), getattr(tr, f)])[order] for f in ("q", "qd", "qdd")]
    else:
        tt = np.unique(np.concatenate([t, bp]))
        s = traj.sample(tt)
        data = [s.q, s.qd, s.qdd]
    k = 180.0 / np.pi if deg else 1.0
    unit = "deg" if deg else "rad"
    labels = [f"angle ({unit})", f"velocity ({unit}/s)", f"acceleration ({unit}/s$^2$)"]
    names = list(joint_names) if joint_names is not None else [f"joint{i + 1}" for i in range(traj.n_joints)]
    fig = Figure(figsize=(8.0, 8.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 1, sharex=True)
    for ax, y, label in zip(axes, data, labels, strict=True):
        for j in range(traj.n_joints):
            ax.plot(tt, k * y[:, j], label=names[j], linewidth=1.4)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    axes[0].legend(loc="best", fontsize="small", ncol=min(traj.n_joints, 5))
    if title:
        fig.suptitle(title)
    if path is not None:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(p, dpi=110)
    return fig
