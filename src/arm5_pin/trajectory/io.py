"""Resampling at a servo rate and export (CSV, JSON) of any trajectory.

These functions take any object that follows the trajectory protocol (``duration``,
``n_joints``, ``sample(t)``); :class:`~arm5_pin.trajectory.base.Trajectory` exposes them as
methods (``resample``, ``to_csv``, ``to_json``).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .errors import TrajectoryError, check_rate


def resample_times(duration: float, rate_hz: float) -> np.ndarray:
    """``0, 1/rate_hz, 2/rate_hz, ...`` (s) up to ``duration``, which is always the last entry.

    A grid point closer than 1e-9 periods to ``duration`` is replaced by ``duration`` itself.
    """
    rate = check_rate(rate_hz)
    dt = 1.0 / rate
    n = int(math.floor(duration * rate + 1e-9))
    t = np.arange(n + 1) * dt
    if duration - t[-1] > 1e-9 * dt:
        t = np.append(t, duration)
    else:
        t[-1] = duration
    return t


def _names(traj: Any, joint_names: Sequence[str] | None) -> list[str]:
    if joint_names is None:
        return [f"joint{i + 1}" for i in range(traj.n_joints)]
    names = [str(n) for n in joint_names]
    if len(names) != traj.n_joints:
        raise TrajectoryError("joint_names", f"expected {traj.n_joints} names, got {len(names)}")
    return names


def write_csv(
    traj: Any,
    path: str | Path,
    rate_hz: float = 50.0,
    joint_names: Sequence[str] | None = None,
    derivatives: bool = False,
) -> Path:
    """Write ``traj`` sampled at ``rate_hz`` (Hz) to ``path``: header ``t,joint1,...`` (s, rad).

    With ``derivatives``, the columns ``<name>_qd`` (rad/s) and ``<name>_qdd`` (rad/s^2) follow.
    Numbers are written with 17 significant digits (exact round trip of a float64).
    """
    names = _names(traj, joint_names)
    t = resample_times(traj.duration, rate_hz)
    s = traj.sample(t)
    header = ["t", *names]
    cols = [t[:, None], s.q]
    if derivatives:
        header += [f"{n}_qd" for n in names] + [f"{n}_qdd" for n in names]
        cols += [s.qd, s.qdd]
    data = np.hstack(cols)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows([[f"{x:.17g}" for x in row] for row in data])
    return path


def read_csv(path: str | Path, joint_names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """``(times [s] (N,), q [rad] (N, n))`` from a CSV as :func:`write_csv` writes it.

    The header must hold ``t`` and every name of ``joint_names``; the columns are found by
    name, so extra columns (``<name>_qd``, ...) are ignored. The times must increase.

    Raises:
        TrajectoryError: The file cannot be read, a column is missing, a value is not a finite
            number (the line is named), or the times do not increase.
    """
    path = Path(path)
    try:
        with path.open(newline="", encoding="utf-8") as f:
            rows = [row for row in csv.reader(f) if row]
    except OSError as exc:
        raise TrajectoryError("csv", f"cannot read {str(path)!r}: {exc.strerror or exc}") from exc
    if len(rows) < 2:
        raise TrajectoryError("csv", f"{path}: expected a header and at least one row")
    header = [h.strip() for h in rows[0]]
    wanted = ["t", *joint_names]
    missing = [w for w in wanted if w not in header]
    if missing:
        raise TrajectoryError("csv", f"{path}: missing columns {', '.join(missing)} (header: {','.join(header)})")
    cols = [header.index(w) for w in wanted]
    data = np.empty((len(rows) - 1, len(cols)))
    for k, row in enumerate(rows[1:]):
        try:
            data[k] = [float(row[c]) for c in cols]
        except (ValueError, IndexError):
            raise TrajectoryError("csv", f"{path}:{k + 2}: expected numbers in columns {','.join(wanted)}") from None
    if not np.isfinite(data).all():
        k = int(np.argwhere(~np.isfinite(data))[0, 0])
        raise TrajectoryError("csv", f"{path}:{k + 2}: values must be finite")
    if np.any(np.diff(data[:, 0]) <= 0):
        k = int(np.flatnonzero(np.diff(data[:, 0]) <= 0)[0])
        raise TrajectoryError("csv", f"{path}:{k + 3}: column t must increase")
    return data[:, 0], data[:, 1:]


def to_json(
    traj: Any, path: str | Path | None = None, rate_hz: float = 50.0, joint_names: Sequence[str] | None = None
) -> dict[str, Any]:
    """``traj`` sampled at ``rate_hz`` as a JSON-ready dict; written to ``path`` when given."""
    names = _names(traj, joint_names)
    t = resample_times(traj.duration, rate_hz)
    q = traj.sample(t).q
    out = {
        "units": {"t": "s", "q": "rad"},
        "rate_hz": float(rate_hz),
        "duration_s": float(traj.duration),
        "joint_names": names,
        "t": t.tolist(),
        "q": q.tolist(),
    }
    if path is not None:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(out), encoding="utf-8")
    return out
