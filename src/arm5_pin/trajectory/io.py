"""Resampling at a servo rate and export (CSV, JSON) of any trajectory.

These functions take any object that follows the trajectory protocol (``duration``,
``n_joints``, ``sample(t)``); :class:`~arm5_pin.trajectory.base.Trajectory` exposes them as
methods (``resample``, ``to_csv``, ``to_json``).
"""

from __future__ import annotations

import csv
import io as _io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .errors import (
    MAX_SAMPLES,
    TrajectoryError,
    check_duration,
    check_flag,
    check_names,
    check_path,
    check_rate,
    check_trajectory,
)


def resample_times(duration: float, rate_hz: float) -> np.ndarray:
    """``0, 1/rate_hz, 2/rate_hz, ...`` (s) up to ``duration``, which is always the last entry.

    A grid point closer than 1e-9 periods to ``duration`` is replaced by ``duration`` itself.

    Raises:
        TrajectoryError: A bad duration or rate, or more than :data:`~.errors.MAX_SAMPLES`
            time points.
    """
    T = check_duration(duration)
    rate = check_rate(rate_hz)
    dt = 1.0 / rate
    n = int(math.floor(T * rate + 1e-9))
    if n + 1 > MAX_SAMPLES:
        raise TrajectoryError("rate_hz", f"{rate:g} Hz for {T:g} s gives {n + 1} time points, more than {MAX_SAMPLES}")
    t = np.arange(n + 1) * dt
    if T - t[-1] > 1e-9 * dt:
        t = np.append(t, T)
    else:
        t[-1] = T
    return t


def _names(traj: Any, joint_names: Sequence[str] | None) -> list[str]:
    if joint_names is None:
        return [f"joint{i + 1}" for i in range(traj.n_joints)]
    return check_names(joint_names, traj.n_joints)


def _write(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` (its folder created); a failure is a :class:`TrajectoryError`."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8", newline="")
    except OSError as exc:
        raise TrajectoryError("path", f"cannot write {str(path)!r}: {exc.strerror or exc}") from exc
    return path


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
    check_trajectory(traj)
    path = check_path(path)
    derivatives = check_flag(derivatives, "derivatives")
    names = _names(traj, joint_names)
    t = resample_times(traj.duration, rate_hz)
    s = traj.sample(t)
    header = ["t", *names]
    cols = [t[:, None], s.q]
    if derivatives:
        header += [f"{n}_qd" for n in names] + [f"{n}_qdd" for n in names]
        cols += [s.qd, s.qdd]
    data = np.hstack(cols)
    buf = _io.StringIO()
    w = csv.writer(buf)
    w.writerow(header)
    w.writerows([[f"{x:.17g}" for x in row] for row in data])
    return _write(path, buf.getvalue())


def read_csv(path: str | Path, joint_names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """``(times [s] (N,), q [rad] (N, n))`` from a CSV as :func:`write_csv` writes it.

    The header must hold ``t`` and every name of ``joint_names``; the columns are found by
    name, so extra columns (``<name>_qd``, ...) are ignored. The times must increase.

    Raises:
        TrajectoryError: The file cannot be read, a column is missing, a value is not a finite
            number (the line is named), or the times do not increase.
    """
    path = check_path(path)
    if isinstance(joint_names, str) or not isinstance(joint_names, Sequence) or not joint_names:
        raise TrajectoryError("joint_names", f"expected a sequence of column names, got {joint_names!r}")
    if not all(isinstance(x, str) and x for x in joint_names):
        raise TrajectoryError("joint_names", f"expected non-empty strings, got {list(joint_names)!r}")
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
    check_trajectory(traj)
    p = check_path(path) if path is not None else None
    names = _names(traj, joint_names)
    t = resample_times(traj.duration, rate_hz)
    q = traj.sample(t).q
    out = {
        "units": {"t": "s", "q": "rad"},
        "rate_hz": check_rate(rate_hz),
        "duration_s": float(traj.duration),
        "joint_names": names,
        "t": t.tolist(),
        "q": q.tolist(),
    }
    if p is not None:
        _write(p, json.dumps(out))
    return out
