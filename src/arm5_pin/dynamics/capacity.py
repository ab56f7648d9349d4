"""What the servos can carry: the payload a pose can hold, the payload-reach curve, sizing servos from the catalogue.

Holding still, joint torque is linear in a payload m at the tool frame's origin:
tau(q, m) = g(q) + m s(q), with s(q) = J(q)^T (0, 0, |g|, 0, 0, 0) (:func:`~.rigid_body.static_torque`
of 1 kg's weight). :func:`payload_capacity` is the largest m that keeps every modelled joint within
its usable stall torque (0 where the arm cannot hold even itself); :func:`payload_reach` takes the
largest of it over configurations sampled within the joint limits, in bins of the tool's horizontal
distance from the base axis (the classic payload-reach curve); :func:`size_servos` picks, per joint,
the smallest catalogue servo whose stall torque covers the largest holding torque over the sampled
workspace with a payload; :func:`holding_margin` is the worst joint's torque margin holding still,
and :func:`margin_workspace` samples the reachable workspace coloured by it (where the arm can
hold its payload, and where a servo stalls).

Example:
    >>> import numpy as np
    >>> from dataclasses import replace
    >>> from arm5_pin import Arm, ArmParams
    >>> from arm5_pin.description.servos import servo_model
    >>> p = ArmParams.default()
    >>> arm = Arm(replace(p, joints=tuple(replace(j, servo_model=servo_model("MG996R", 4.8)) for j in p.joints)))
    >>> round(float(payload_capacity(arm, np.radians([90.0, 0.0, 0.0, 0.0, 90.0]))), 3)   # kg, held straight out
    0.045
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..description.servos import catalogue
from ..exceptions import InputError
from .rigid_body import dynamics_of, gravity_torque, static_torque

if TYPE_CHECKING:  # pragma: no cover
    from ..kinematics.model import Arm


def _capacities(arm: Arm, Q: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Largest payload (kg) per configuration for per-joint torque limits ``limits`` (N m; inf: unchecked)."""
    g0 = gravity_torque(arm, Q)
    weight = np.array([0.0, 0.0, -float(dynamics_of(arm).model.gravity.linear[2]), 0.0, 0.0, 0.0])
    s = static_torque(arm, Q, weight)
    with np.errstate(divide="ignore", invalid="ignore"):
        hi = np.where(s > 0, (limits - g0) / s, np.where(s < 0, (limits + g0) / -s, np.inf))
    hi = np.where(np.isfinite(limits), hi, np.inf)
    holds = np.all((np.abs(g0) <= limits) | ~np.isfinite(limits), axis=-1)
    cap = np.min(hi, axis=-1)
    return np.where(holds, np.maximum(cap, 0.0), 0.0)


def _limits(arm: Arm, usable_fraction: float) -> np.ndarray:
    if (
        isinstance(usable_fraction, bool)
        or not isinstance(usable_fraction, int | float)
        or not 0 < usable_fraction <= 1
    ):
        raise InputError("usable_fraction", f"expected a number in (0, 1], got {usable_fraction!r}")
    models = arm.params.servo_models
    if all(m is None for m in models):
        raise InputError("arm", "has no servo models: name one per joint ([servos.<joint>] model = ...)")
    return np.array([np.inf if m is None else usable_fraction * m.stall_torque for m in models])


def payload_capacity(arm: Arm, q: object, usable_fraction: float = 1.0) -> np.ndarray | float:
    """Largest payload (kg) at the tool that the servos hold at ``q`` (rad, ``(n,)`` or ``(..., n)``).

    On top of the arm's own payload (:attr:`Arm.payload`). 0 where the arm cannot hold itself;
    ``inf`` where no modelled joint feels the payload.

    Raises:
        InputError: The arm has no servo models, or a bad ``usable_fraction``.
    """
    qq = arm.check_q(q, batched=True)
    cap = _capacities(arm, qq.reshape(-1, arm.nq), _limits(arm, usable_fraction)).reshape(qq.shape[:-1])
    return float(cap) if cap.ndim == 0 else cap


@dataclass
class PayloadReach:
    """The payload-reach curve.

    Attributes:
        reach: Bin centres: horizontal distance of the tool from the base axis (m), ``(B,)``.
        payload: Largest payload held in some sampled configuration of the bin (kg), ``(B,)``; NaN
            for an empty bin.
        q: That configuration (rad), ``(B, n)`` (NaN rows for empty bins).
        samples: Configurations sampled per bin, ``(B,)``.
    """

    reach: np.ndarray
    payload: np.ndarray
    q: np.ndarray
    samples: np.ndarray

    def plot(self, path: str | None = None) -> object:
        """The curve as a matplotlib ``Figure`` (payload in g against reach in m), saved to ``path`` if given."""
        from matplotlib.figure import Figure

        fig = Figure(figsize=(6, 4))
        ax = fig.add_subplot()
        ok = np.isfinite(self.payload)
        ax.plot(self.reach[ok], 1e3 * self.payload[ok], marker="o")
        ax.set_xlabel("reach: horizontal distance of the tool from the base axis (m)")
        ax.set_ylabel("largest payload held (g)")
        ax.grid(True, alpha=0.3)
        ax.set_title("payload-reach")
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=100)
        return fig


def payload_reach(
    arm: Arm, bins: int = 10, samples: int = 20000, seed: int = 0, usable_fraction: float = 1.0
) -> PayloadReach:
    """The largest payload (kg) per reach bin, over ``samples`` configurations drawn within the limits.

    Raises:
        InputError: No servo models, or bad ``bins``/``samples``.
    """
    for name, v in (("bins", bins), ("samples", samples)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise InputError(name, f"expected a positive integer, got {v!r}")
    limits = _limits(arm, usable_fraction)
    Q = arm.random_configuration(samples, seed)
    cap = _capacities(arm, Q, limits)
    p = arm.fk(Q)[:, :3, 3]
    r = np.hypot(p[:, 0], p[:, 1])
    edges = np.linspace(0.0, float(r.max()) * (1 + 1e-9), bins + 1)
    which = np.clip(np.searchsorted(edges, r, side="right") - 1, 0, bins - 1)
    best = np.full(bins, np.nan)
    best_q = np.full((bins, arm.nq), np.nan)
    count = np.bincount(which, minlength=bins)
    for b in range(bins):
        idx = np.flatnonzero(which == b)
        if idx.size:
            k = idx[int(np.argmax(cap[idx]))]
            best[b], best_q[b] = cap[k], Q[k]
    return PayloadReach(reach=0.5 * (edges[:-1] + edges[1:]), payload=best, q=best_q, samples=count)


def holding_margin(arm: Arm, q: object, usable_fraction: float = 1.0) -> np.ndarray | float:
    """The worst modelled joint's margin holding still at ``q`` (rad, ``(n,)`` or ``(..., n)``).

    The margin of a joint is ``(f stall - |g(q)|) / (f stall)``: the share of its usable stall
    torque (``f = usable_fraction``) left over when it holds the arm and its payload
    (:attr:`Arm.payload`) against gravity; < 0 where that servo stalls. The same number as
    :func:`~arm5_pin.dynamics.check.check_pose`'s ``margin``.

    Raises:
        InputError: The arm has no servo models, or a bad ``usable_fraction``.
        ConfigurationError: ``q`` is not finite numbers with last axis n.
    """
    limits = _limits(arm, usable_fraction)
    qq = arm.check_q(q, batched=True)
    tau = np.abs(gravity_torque(arm, qq.reshape(-1, arm.nq)))
    modelled = np.isfinite(limits)
    margin = np.min((limits[modelled] - tau[:, modelled]) / limits[modelled], axis=-1).reshape(qq.shape[:-1])
    return float(margin) if margin.ndim == 0 else margin


@dataclass
class MarginWorkspace:
    """The reachable workspace with the worst holding margin at each sample (:func:`margin_workspace`).

    Attributes:
        workspace: The sampled workspace (:class:`~arm5_pin.kinematics.workspace.Workspace`).
        margin: Worst joint's holding margin per sample, ``(N,)`` (< 0: a servo stalls there).
        payload_kg: The payload the margins hold (kg).
    """

    workspace: object
    margin: np.ndarray
    payload_kg: float

    @property
    def holdable(self) -> float:
        """Share of the sampled configurations in which every servo holds (margin >= 0)."""
        return float(np.mean(self.margin >= 0.0))

    def figures(self, max_points: int = 60_000) -> dict[str, object]:
        """Side and top views coloured by the margin (red: a servo stalls; green: torque to spare).

        Where several samples fall on one spot the worst margin is the one seen.
        """
        from ..kinematics.workspace import workspace_figures

        return workspace_figures(self.workspace, max_points, **self._colouring())  # type: ignore[arg-type]

    def plot(self, out_dir: str, prefix: str = "margin") -> list[object]:
        """Write the two views as ``<prefix>_side.png`` and ``<prefix>_top.png`` into ``out_dir``."""
        from ..kinematics.workspace import plot_workspace

        return plot_workspace(self.workspace, out_dir, prefix=prefix, **self._colouring())  # type: ignore[arg-type]

    def _colouring(self) -> dict[str, object]:
        label = f"worst servo's holding margin with {1e3 * self.payload_kg:.0f} g (< 0: stalls)"
        return {"values": self.margin, "label": label, "cmap": "RdYlGn", "limits": (-1.0, 1.0), "best": "low"}


def margin_workspace(arm: Arm, samples: int = 20000, seed: int = 0, usable_fraction: float = 1.0) -> MarginWorkspace:
    """The reachable workspace (``samples`` configurations within the limits) with the worst holding
    margin at each, for the arm's payload (:attr:`Arm.payload`; set it with ``arm.set_payload``).

    Raises:
        InputError: No servo models, or a bad ``samples`` or ``usable_fraction``.
    """
    from ..kinematics.workspace import sample_workspace

    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise InputError("samples", f"expected a positive integer, got {samples!r}")
    _limits(arm, usable_fraction)
    ws = sample_workspace(arm, samples=samples, seed=seed)
    margin = np.asarray(holding_margin(arm, ws.q, usable_fraction), dtype=float).reshape(-1)
    return MarginWorkspace(workspace=ws, margin=margin, payload_kg=float(dynamics_of(arm).payload_mass))


@dataclass
class ServoChoice:
    """The servo :func:`size_servos` chose for one joint.

    Attributes:
        joint: Joint name.
        torque: Largest holding torque over the sampled workspace with the payload (N m).
        q: The configuration where it occurs (rad).
        servo: The chosen catalogue servo's name, or ``None`` when none is strong enough.
        stall_torque: Its stall torque at the voltage (N m; NaN without one).
        margin: Torque left at the worst configuration, as a fraction of the usable stall torque.
    """

    joint: str
    torque: float
    q: np.ndarray
    servo: str | None
    stall_torque: float
    margin: float


def size_servos(
    arm: Arm,
    payload_kg: float = 0.0,
    *,
    voltage: float | None = None,
    margin: float = 0.0,
    usable_fraction: float = 1.0,
    samples: int = 20000,
    seed: int = 0,
) -> list[ServoChoice]:
    """Per joint, the weakest catalogue servo whose usable stall torque holds the arm with ``payload_kg`` everywhere.

    The holding torque is taken over ``samples`` configurations within the limits (the worst one
    per joint); a servo qualifies when ``usable_fraction * stall >= (1 + margin) * torque`` at
    ``voltage`` (V; default each servo's first datasheet voltage; servos whose range excludes it
    are skipped).

    Raises:
        InputError: A negative payload or margin, or bad counts.
    """
    if isinstance(payload_kg, bool) or not isinstance(payload_kg, int | float) or not payload_kg >= 0:
        raise InputError("payload_kg", f"expected a mass >= 0 kg, got {payload_kg!r}")
    if isinstance(margin, bool) or not isinstance(margin, int | float) or not margin >= 0:
        raise InputError("margin", f"expected a fraction >= 0, got {margin!r}")
    if (
        isinstance(usable_fraction, bool)
        or not isinstance(usable_fraction, int | float)
        or not 0 < usable_fraction <= 1
    ):
        raise InputError("usable_fraction", f"expected a number in (0, 1], got {usable_fraction!r}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise InputError("samples", f"expected a positive integer, got {samples!r}")
    Q = np.vstack([arm.random_configuration(samples, seed), arm.neutral()[None]])
    weight = np.array([0.0, 0.0, -float(dynamics_of(arm).model.gravity.linear[2]), 0.0, 0.0, 0.0])
    tau = np.abs(gravity_torque(arm, Q) + payload_kg * static_torque(arm, Q, weight))
    options = []
    for entry in catalogue().values():
        lo, hi = entry.voltage_range
        if voltage is not None and not lo - 1e-9 <= voltage <= hi + 1e-9:
            continue
        m = entry.at(entry.points[0][0] if voltage is None else voltage)
        options.append((m.stall_torque, m.name))
    options.sort()
    out = []
    for j, name in enumerate(arm.joint_names):
        k = int(np.argmax(tau[:, j]))
        need = float(tau[k, j])
        pick = next(((s, n) for s, n in options if usable_fraction * s >= (1.0 + margin) * need), None)
        stall = pick[0] if pick else math.nan
        left = (usable_fraction * stall - need) / (usable_fraction * stall) if pick else math.nan
        out.append(ServoChoice(name, need, Q[k].copy(), pick[1] if pick else None, stall, left))
    return out


__all__ = [
    "MarginWorkspace",
    "PayloadReach",
    "ServoChoice",
    "holding_margin",
    "margin_workspace",
    "payload_capacity",
    "payload_reach",
    "size_servos",
]
