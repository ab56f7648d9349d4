"""The trajectory planner's exception and the input checks every planner shares.

Every check raises :class:`TrajectoryError`, a :class:`ValueError` (and an
:class:`~arm5_pin.exceptions.Arm5Error`) whose message starts with the name of the bad field.
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import InputError


class TrajectoryError(InputError):
    """A trajectory cannot be planned from the given input.

    Attributes:
        field: Name of the offending argument, e.g. ``duration`` or ``velocity_limit``.
    """


def check_duration(value: object, field: str = "duration") -> float:
    """``value`` as a finite float > 0 (s)."""
    try:
        T = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise TrajectoryError(field, f"expected a number of seconds, got {value!r}") from exc
    if not math.isfinite(T) or T <= 0.0:
        raise TrajectoryError(field, f"must be finite and > 0 s, got {T}")
    return T


def check_vector(value: object, field: str, n: int | None = None) -> np.ndarray:
    """``value`` as a finite 1-D float array (of length ``n`` when given)."""
    try:
        x = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TrajectoryError(field, f"expected numbers, got {value!r}") from exc
    if x.ndim == 0:
        x = x.reshape(1)
    if x.ndim != 1:
        raise TrajectoryError(field, f"expected a 1-D sequence, got shape {x.shape}")
    if n is not None and x.shape[0] != n:
        raise TrajectoryError(field, f"expected {n} values (one per joint), got {x.shape[0]}")
    bad = ~np.isfinite(x)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise TrajectoryError(field, f"entry {k} is {x[k]}; values must be finite")
    return x


def check_optional_vector(value: object, field: str, n: int) -> np.ndarray:
    """Like :func:`check_vector`, but ``None`` gives zeros and a scalar is broadcast to ``n``."""
    if value is None:
        return np.zeros(n)
    if np.ndim(value) == 0:
        return np.full(n, check_vector(value, field, 1)[0])
    return check_vector(value, field, n)


def check_positive(value: object, field: str, n: int) -> np.ndarray:
    """A limit: a scalar (broadcast) or ``n`` values, each finite and > 0."""
    x = np.full(n, check_vector(value, field, 1)[0]) if np.ndim(value) == 0 else check_vector(value, field, n)
    if (x <= 0.0).any():
        k = int(np.flatnonzero(x <= 0.0)[0])
        raise TrajectoryError(field, f"entry {k} is {x[k]}; limits must be > 0")
    return x


def check_duration_at_least(duration: object, T_min: float, field: str = "duration") -> float:
    """``duration`` (s) checked to be at least ``T_min`` (s); ``None`` gives ``T_min``."""
    if duration is None:
        return T_min
    T = check_duration(duration, field)
    if T < T_min * (1.0 - 1e-12):
        raise TrajectoryError(field, f"{T:.6g} s is shorter than the {T_min:.6g} s the limits allow")
    return max(T, T_min)


def check_endpoints(q0: object, qf: object, n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Start and end configurations (rad) of a move: finite, of equal length (``n`` when given)."""
    a = check_vector(q0, "q0", n)
    b = check_vector(qf, "qf", a.shape[0])
    return a, b


def check_rate(rate_hz: object, field: str = "rate_hz") -> float:
    """A sample rate: finite and > 0 (Hz)."""
    return check_duration(rate_hz, field)


def check_within(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, field: str, tol: float = 1e-12) -> None:
    """Raise unless every row of ``q`` (rad) lies within ``[lower, upper]`` widened by ``tol``."""
    q2 = np.atleast_2d(q)
    bad = (q2 < lower - tol) | (q2 > upper + tol)
    if bad.any():
        row, j = (int(v) for v in np.argwhere(bad)[0])
        where = f"row {row}, " if q.ndim == 2 else ""
        raise TrajectoryError(
            field,
            f"{where}joint {j + 1} = {q2[row, j]:.6g} rad is outside the joint limits "
            f"[{lower[j]:.6g}, {upper[j]:.6g}] rad",
        )


def check_floats(value: object, field: str, n: int | None = None) -> list[float]:
    """Like :func:`check_vector` but returns a list of floats (fast for short vectors)."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == 1:
        xs = value.tolist()
    elif type(value) in (list, tuple):
        try:
            xs = [float(v) for v in value]  # type: ignore[union-attr]
        except (TypeError, ValueError):
            return check_vector(value, field, n).tolist()
    else:
        return check_vector(value, field, n).tolist()
    # the sum of finite numbers times 0 is 0; NaN or inf (or an overflowing sum) make it NaN
    if not xs or (n is not None and len(xs) != n) or sum(xs) * 0.0 != 0.0:
        return check_vector(value, field, n).tolist()  # raises with the detailed message
    return xs


def check_positive_floats(value: object, field: str, n: int) -> list[float]:
    """Like :func:`check_positive` but returns a list of floats (fast for short vectors)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        x = float(value)
        if math.isfinite(x) and x > 0.0:
            return [x] * n
        return check_positive(value, field, n).tolist()
    xs = check_floats(value, field, n) if np.ndim(value) == 1 else check_positive(value, field, n).tolist()
    if min(xs) <= 0.0:
        return check_positive(value, field, n).tolist()  # raises
    return xs
