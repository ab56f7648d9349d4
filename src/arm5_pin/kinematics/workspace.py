"""The reachable workspace of the arm within its joint limits, with manipulability.

Many configurations are drawn uniformly within the joint limits and pushed through a batched
forward kinematics; each tool position gets Yoshikawa's translational manipulability
w = sqrt(det(J_v J_v^T)) (m^3) of the 3 x n linear part of the paper's Jacobian (Eq. 14,
Pinocchio's ``world_aligned``). For the paper's geometry the closed forms
:func:`dh.paper_fk` / :func:`dh.paper_jacobian` are used; for any other DH table the generic
product :func:`dh.dh_frames` with the geometric Jacobian J_v,i = z_{i-1} x (o_n - o_{i-1}).
Both are numpy, batched in chunks: 200 000 configurations take well under a second. Any other
arm (a URDF, or DH rows with a ``[tool]`` offset) goes through Pinocchio's FK and frame
Jacobian of its tool frame, configuration by configuration (a few microseconds each).

Numbers reported (SI): the largest distance of the tool from the base origin (bounded by
:attr:`ArmParams.reach`), the largest horizontal radius, the z range, a volume estimate (the
cross-section in joint 1's plane swept through joint 1's range, or occupied voxels for arms
that leave that plane), and the largest manipulability with its configuration.

Plots (matplotlib, imported only when a plot is asked for, drawn on figures of their own without
pyplot, so the caller's backend and open figures are left alone): a side view in the arm's
vertical plane and a top view, coloured by manipulability; :func:`workspace_figures` returns
them (a notebook shows them inline), :func:`plot_workspace` writes them as PNG.

Example:
    >>> ws = sample_workspace(samples=20_000, seed=0)
    >>> bool(ws.reach <= ws.reach_bound)
    True
    >>> ws.points.shape, ws.manipulability.shape
    ((20000, 3), (20000,))
"""

from __future__ import annotations

import functools
import io
import logging
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..description.params import ArmParams
from ..exceptions import ParamsError
from . import dh
from .model import Arm

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

log = logging.getLogger(__name__)

#: Configurations per batch (bounds the memory of the generic route to ~100 MB).
CHUNK = 25_000


def _cell_keys(cells: np.ndarray) -> np.ndarray:
    """One int64 per row of an ``(n, k)`` integer array, equal iff the rows are equal."""
    shifted = cells - cells.min(axis=0)
    key = np.zeros(len(cells), dtype=np.int64)
    for column, size in zip(shifted.T, shifted.max(axis=0) + 1, strict=True):
        key = key * int(size) + column
    return key


def _count_distinct(cells: np.ndarray) -> int:
    """Number of distinct rows of an ``(n, k)`` integer array."""
    return int(np.unique(_cell_keys(cells)).shape[0])


def translational_manipulability(J: np.ndarray) -> np.ndarray:
    """sqrt(det(J_v J_v^T)) of the linear rows of stacked ``(..., 6, n)`` Jacobians (m^3)."""
    Jv = J[..., :3, :]
    return np.sqrt(np.maximum(np.linalg.det(Jv @ np.swapaxes(Jv, -1, -2)), 0.0))


@dataclass(frozen=True)
class Workspace:
    """Sampled reachable workspace.

    Attributes:
        q: ``(n, nq)`` the configurations (rad), uniform within the joint limits.
        points: ``(n, 3)`` tool positions in ``base_link`` (m).
        manipulability: ``(n,)`` translational manipulability (m^3).
        voxel: Edge of the voxels of :attr:`voxel_volume` (m).
        cell: Edge of the (r, z) cells of :attr:`revolution_volume` (m).
        q_span: Range of joint 1, upper - lower (rad).
        theta1_offset: DH theta offset of joint 1 (rad): the arm's plane is at yaw
            ``theta1_sign * q1 + theta1_offset``.
        reach_bound: The description's bound on the distance from the base origin (m).
        route: ``"closed form"`` (the paper's equations), ``"DH product"`` or ``"Pinocchio"``.
        theta1_sign: +1, or -1 when joint 1 turns about -z of the base (a URDF arm).
        axis_xy: Where joint 1's axis crosses the base's xy plane (m); the plane coordinates
            are measured from it.
    """

    q: np.ndarray
    points: np.ndarray
    manipulability: np.ndarray
    voxel: float
    cell: float
    q_span: float
    theta1_offset: float
    reach_bound: float
    route: str
    theta1_sign: float = 1.0
    axis_xy: tuple[float, float] = (0.0, 0.0)

    @property
    def samples(self) -> int:
        return int(self.points.shape[0])

    @property
    def reach(self) -> float:
        """Largest distance of the tool from the base origin (m)."""
        return float(np.max(np.linalg.norm(self.points, axis=1)))

    @property
    def radius(self) -> float:
        """Largest horizontal distance of the tool from the base axis (m)."""
        return float(np.max(np.hypot(self.points[:, 0], self.points[:, 1])))

    @property
    def z_range(self) -> tuple[float, float]:
        """Lowest and highest tool height (m)."""
        return float(self.points[:, 2].min()), float(self.points[:, 2].max())

    @cached_property
    def voxels(self) -> int:
        """Number of voxels (edge :attr:`voxel`) that hold at least one sample."""
        cells = np.floor(self.points / self.voxel).astype(np.int64)
        return _count_distinct(cells)

    @property
    def voxel_volume(self) -> float:
        """Volume estimate from the 3-D samples (m^3): occupied voxels x voxel volume.

        Boundary voxels count whole (over-estimate), unsampled interior voxels not at all
        (under-estimate); it needs many samples per voxel to converge.
        """
        return self.voxels * self.voxel**3

    def plane_coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """Each sample in the vertical plane of joint 1: (r, out-of-plane offset) (m).

        r = x cos(theta1) + y sin(theta1) (signed: negative when the arm reaches back over its
        base), offset = -x sin(theta1) + y cos(theta1), with theta1 = q1 + theta_offset1 (or, for
        a URDF arm, the yaw of the arm's plane, :attr:`theta1_sign` q1 + :attr:`theta1_offset`).
        """
        t1 = self.theta1_sign * self.q[:, 0] + self.theta1_offset
        c, s = np.cos(t1), np.sin(t1)
        x, y = self.points[:, 0] - self.axis_xy[0], self.points[:, 1] - self.axis_xy[1]
        return x * c + y * s, -x * s + y * c

    @cached_property
    def planar(self) -> bool:
        """Whether the chain after joint 1 stays in joint 1's vertical plane (offset < 1e-9 m; 1e-5 m
        for a URDF arm, whose CAD origins are rounded)."""
        tol = 1e-9 if self.route != "Pinocchio" else 1e-5
        return bool(np.max(np.abs(self.plane_coordinates()[1])) < tol)

    @cached_property
    def revolution_volume(self) -> float | None:
        """Volume (m^3) as a solid of revolution, or ``None`` if the arm is not :attr:`planar`.

        Joint 1 turns the whole arm about the base z axis, so the workspace is its cross-section
        in the (r, z) plane swept through the range of theta1 (width D): V = sum over occupied
        cells of |r| dA times the angle swept, D where only one sign of r is reached at that
        |r| and z, min(2 D, 2 pi) where both are. The cross-section is 2-D (cell edge
        :attr:`cell`), so it converges with far fewer samples than voxels.
        """
        if not self.planar:
            return None
        r, _ = self.plane_coordinates()
        span = min(float(self.q_span), 2 * np.pi)
        ir = np.floor(np.abs(r) / self.cell).astype(np.int64)
        iz = np.floor(self.points[:, 2] / self.cell).astype(np.int64)
        key = _cell_keys(np.stack([ir, iz], axis=1))
        both = np.intersect1d(key[r >= 0], key[r < 0])  # cells reached with both signs of r
        cells, first = np.unique(key, return_index=True)
        angle = np.where(np.isin(cells, both), min(2 * span, 2 * np.pi), span)
        return float(np.sum((ir[first] + 0.5) * self.cell * self.cell**2 * angle))

    @property
    def volume(self) -> float:
        """Best volume estimate (m^3): :attr:`revolution_volume`, else :attr:`voxel_volume`."""
        v = self.revolution_volume
        return v if v is not None else self.voxel_volume

    @property
    def max_manipulability(self) -> float:
        """Largest translational manipulability among the samples (m^3)."""
        return float(np.max(self.manipulability))

    @property
    def q_at_max(self) -> np.ndarray:
        """The configuration (rad) with the largest manipulability."""
        return self.q[int(np.argmax(self.manipulability))]

    def summary(self) -> dict:
        """The numbers, JSON-ready (SI units; the keys say which)."""
        z0, z1 = self.z_range
        return {
            "samples": self.samples,
            "route": self.route,
            "reach_m": self.reach,
            "reach_bound_m": self.reach_bound,
            "radius_m": self.radius,
            "z_min_m": z0,
            "z_max_m": z1,
            "volume_m3": self.volume,
            "revolution_volume_m3": self.revolution_volume,
            "cell_m": self.cell,
            "voxel_volume_m3": self.voxel_volume,
            "voxel_m": self.voxel,
            "voxels": self.voxels,
            "max_manipulability_m3": self.max_manipulability,
            "q_at_max_manipulability_rad": self.q_at_max,
            "median_manipulability_m3": float(np.median(self.manipulability)),
        }


def sample_workspace(
    arm: Arm | ArmParams | None = None, samples: int = 200_000, seed: int = 0, voxel: float = 0.01, cell: float = 0.005
) -> Workspace:
    """Sample the reachable workspace within the joint limits.

    Args:
        arm: Any arm (an :class:`Arm` or its :class:`ArmParams`, DH rows or a URDF; default the
            paper's arm).
        samples: Number of configurations, drawn uniformly within the limits.
        seed: Seed of the configurations.
        voxel: Voxel edge of the 3-D volume estimate (m).
        cell: Cell edge of the cross-section of the solid-of-revolution estimate (m).

    Raises:
        ValueError: ``samples`` < 1, or ``voxel`` or ``cell`` not > 0.
    """
    if samples < 1:
        raise ValueError(f"samples: must be at least 1, got {samples}")
    if not voxel > 0:
        raise ValueError(f"voxel: must be > 0 m, got {voxel}")
    if not cell > 0:
        raise ValueError(f"cell: must be > 0 m, got {cell}")
    params = arm.params if isinstance(arm, Arm) else (arm if arm is not None else ArmParams.default())
    rng = np.random.default_rng(seed)
    q = rng.uniform(params.lower, params.upper, size=(samples, params.n_joints))
    geometry: dh.PaperGeometry | None = None
    model: Arm | None = None
    sign, offset = 1.0, 0.0
    if params.has_dh and not params.tool.offset:
        try:
            geometry = dh.PaperGeometry.from_params(params)
        except ParamsError:
            geometry = None
        route = "closed form" if geometry is not None else "DH product"
        table = params.dh_table
        offset = float(params.joints[0].dh.theta_offset)
        reach_bound = params.reach
    else:
        route = "Pinocchio"
        model = arm if isinstance(arm, Arm) else Arm(params)
        reach_bound = model.reach
    points = np.empty((samples, 3))
    w = np.empty(samples)
    for start in range(0, samples, CHUNK):
        qs = q[start : start + CHUNK]
        if model is not None:
            T, J = model.fk(qs), model.jacobian(qs)
        elif geometry is not None:
            T, J = dh.paper_fk(qs, geometry), dh.paper_jacobian(qs, geometry)
        else:
            T, J = dh.dh_jacobian(table, qs)
        points[start : start + CHUNK] = T[:, :3, 3]
        w[start : start + CHUNK] = translational_manipulability(J)
        log.debug("workspace: %d of %d configurations", min(start + CHUNK, samples), samples)
    axis_xy = (0.0, 0.0)
    if model is not None:
        sign, offset, axis_xy = _yaw_offset(model, q, points)
    return Workspace(
        q=q,
        points=points,
        manipulability=w,
        voxel=float(voxel),
        cell=float(cell),
        q_span=float(params.upper[0] - params.lower[0]),
        theta1_offset=offset,
        reach_bound=reach_bound,
        route=route,
        theta1_sign=sign,
        axis_xy=axis_xy,
    )


def _yaw_offset(arm: Arm, q: np.ndarray, points: np.ndarray) -> tuple[float, float, tuple[float, float]]:
    """(sign, offset, axis point) with which the yaw of the tool's horizontal direction follows joint 1.

    The sign is that of joint 1's axis along the base z, the axis point where that axis crosses
    z = 0 (m); the offset the circular mean of atan2(y, x) - sign q1 over the samples (measured
    from the axis point), weighted by their horizontal radius.
    """
    from .structure import joint_axes

    pts, dirs, _ = joint_axes(arm)
    sign = 1.0 if dirs[0][2] >= 0.0 else -1.0
    u, c = dirs[0], pts[0]
    c = c - (c[2] / u[2]) * u if abs(u[2]) > 1e-9 else c
    x, y = points[:, 0] - c[0], points[:, 1] - c[1]
    rh = np.hypot(x, y)
    d = np.arctan2(y, x) - sign * q[:, 0]
    offset = float(np.arctan2(np.sum(rh * np.sin(d)), np.sum(rh * np.cos(d))))
    return sign, offset, (float(c[0]), float(c[1]))


def workspace_figures(
    ws: Workspace,
    max_points: int = 60_000,
    *,
    values: np.ndarray | None = None,
    label: str | None = None,
    cmap: str = "viridis",
    limits: tuple[float, float] | None = None,
    best: str = "high",
) -> dict[str, Figure]:
    """The side view and the top view as matplotlib figures, ``{"side": ..., "top": ...}``.

    Side view: height z against the signed distance in the arm's vertical plane,
    r = x cos(theta1) + y sin(theta1) (negative when the arm reaches back over its base).
    Top view: x against y. Points are coloured by translational manipulability (10^-3 m^3), or by
    ``values`` (one per sample, named ``label``, drawn with ``cmap`` between ``limits``), and
    drawn so that the best value at a spot is the one seen (``best="high"``: drawn in increasing
    order; ``"low"``: decreasing).

    The figures are made without pyplot (on an Agg canvas): the caller's backend is not
    switched and no global figure is left open. They carry a PNG representation, so Jupyter
    shows a returned figure inline whatever its matplotlib set-up.

    Raises:
        ValueError: ``values`` is not one finite number per sample, or ``best`` is not high/low.
    """
    if values is None:
        colour = ws.manipulability * 1e3
        label = label or r"translational manipulability $\sqrt{\det J_v J_v^T}$ ($10^{-3}$ m$^3$)"
    else:
        colour = np.asarray(values, dtype=float)
        if colour.shape != (ws.samples,) or not np.isfinite(colour).all():
            raise ValueError(f"values: expected {ws.samples} finite numbers, got shape {colour.shape}")
        label = label or "value"
    if best not in ("high", "low"):
        raise ValueError(f"best: expected 'high' or 'low', got {best!r}")
    rng = np.random.default_rng(0)
    idx = rng.choice(ws.samples, size=min(max_points, ws.samples), replace=False)
    order = np.argsort(colour[idx])
    idx = idx[order if best == "high" else order[::-1]]
    p, w = ws.points[idx], colour[idx]
    r = ws.plane_coordinates()[0][idx]
    vmin, vmax = limits if limits is not None else (None, None)
    views = (
        ("side", r, p[:, 2], "distance in the arm's plane r (m)", "z (m)"),
        ("top", p[:, 0], p[:, 1], "x (m)", "y (m)"),
    )
    figures = {}
    for name, x, y, xl, yl in views:
        fig = _inline_figure_class()(figsize=(7, 6), dpi=110)
        ax = fig.subplots()
        sc = ax.scatter(x, y, c=w, s=1.5, cmap=cmap, vmin=vmin, vmax=vmax, linewidths=0, rasterized=True)
        ax.set_aspect("equal")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_title(f"Reachable workspace, {name} view ({ws.samples} configurations within the limits)", fontsize=9)
        ax.plot([0], [0], "r+", markersize=12)
        ax.grid(True, alpha=0.3)
        fig.colorbar(sc, ax=ax, label=label, shrink=0.85)
        figures[name] = fig
    return figures


@functools.cache
def _inline_figure_class() -> type[Figure]:
    """A matplotlib ``Figure`` on its own Agg canvas with ``_repr_png_`` (matplotlib loads lazily)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    class InlineFigure(Figure):
        def __init__(self, *args: object, **kwargs: object) -> None:
            super().__init__(*args, **kwargs)
            FigureCanvasAgg(self)

        def _repr_png_(self) -> bytes:
            buf = io.BytesIO()
            self.savefig(buf, format="png", bbox_inches="tight")
            return buf.getvalue()

    return InlineFigure


def plot_workspace(
    ws: Workspace, out_dir: str | Path, max_points: int = 60_000, prefix: str = "workspace", **colouring: object
) -> list[Path]:
    """Write :func:`workspace_figures` as ``<prefix>_side.png`` and ``<prefix>_top.png`` into
    ``out_dir`` (created if missing); returns their paths. ``colouring`` goes to
    :func:`workspace_figures` (``values``, ``label``, ``cmap``, ``limits``, ``best``). The caller's
    matplotlib backend is left as it is.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in workspace_figures(ws, max_points, **colouring).items():  # type: ignore[arg-type]
        path = out / f"{prefix}_{name}.png"
        fig.savefig(path, bbox_inches="tight")
        paths.append(path)
    return paths
