"""Plots of trajectories: angle, velocity and acceleration against time (the paper's Figure 4).

Matplotlib is imported here only, when a plot is asked for, and without pyplot: the figure is
drawn on its own Agg canvas, so no display is needed and the user's backend (``%matplotlib
inline``, ``widget``, a GUI one) is neither switched nor touched. The returned
:class:`InlineFigure` renders itself in Jupyter (``_repr_png_``), whether or not pyplot or the
inline backend was ever loaded, and is not registered with pyplot, so it is never shown twice.
"""

from __future__ import annotations

import functools
import io
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import TrajectoryError, check_flag, check_names, check_path, check_rate, check_trajectory
from .io import resample_times

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

#: Resolution of saved and inline figures (dots per inch).
DPI = 110


@functools.cache
def figure_class() -> type[Figure]:
    """:class:`InlineFigure`: a matplotlib ``Figure`` that Jupyter shows as a PNG (built on first use)."""
    from matplotlib.figure import Figure

    class InlineFigure(Figure):
        """A ``Figure`` with ``_repr_png_``: the last expression of a notebook cell shows the plot."""

        def _repr_png_(self) -> bytes:
            buf = io.BytesIO()
            self.savefig(buf, format="png", dpi=DPI)
            return buf.getvalue()

    InlineFigure.__module__ = __name__
    InlineFigure.__qualname__ = "InlineFigure"
    globals()["InlineFigure"] = InlineFigure  # importable by name, so the figure pickles
    return InlineFigure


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
        The matplotlib figure (an ``InlineFigure``: a ``Figure`` that a Jupyter notebook
        displays when it is the value of a cell).

    Raises:
        TrajectoryError: Bad input (the field named), or ``path`` cannot be written.
    """
    check_trajectory(traj)
    p = check_path(path) if path is not None else None
    k = 180.0 / np.pi if check_flag(deg, "deg") else 1.0
    rate = check_rate(rate_hz)
    names = check_names(joint_names, traj.n_joints) if joint_names is not None else None
    if title is not None and not isinstance(title, str):
        raise TrajectoryError("title", f"expected a string, got {title!r}")
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    t = resample_times(traj.duration, rate)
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
    unit = "deg" if k != 1.0 else "rad"
    labels = [f"angle ({unit})", f"velocity ({unit}/s)", f"acceleration ({unit}/s$^2$)"]
    names = names if names is not None else [f"joint{i + 1}" for i in range(traj.n_joints)]
    fig = figure_class()(figsize=(8.0, 8.0), layout="constrained")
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
    if p is not None:
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            fig.savefig(p, dpi=DPI)
        except (OSError, ValueError) as exc:  # ValueError: a suffix matplotlib does not know
            raise TrajectoryError("path", f"cannot write {str(p)!r}: {getattr(exc, 'strerror', None) or exc}") from exc
    return fig
