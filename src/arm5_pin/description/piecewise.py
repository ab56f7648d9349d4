"""The one map between a joint angle and a servo's command: piecewise linear through calibration points.

A servo calibration is a list of points (joint angle in rad, command such as a pulse width in
us) that run strictly one way. :func:`piecewise_linear` is the map through them and, with the
roles swapped, its exact inverse; the description's
:class:`~arm5_pin.description.params.ServoCalibration` and the hardware's
:class:`~arm5_pin.hardware.servo.ServoMap` both go through it, so a pose and its pulses agree
to the last bit wherever they are computed.

Example:
    >>> import numpy as np
    >>> float(piecewise_linear(0.5, np.array([0.0, 1.0, 2.0]), np.array([500.0, 1400.0, 2500.0])))
    950.0
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def piecewise_linear(x: ArrayLike, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """The piecewise-linear map through the points ``(xs[k], ys[k])`` at ``x`` (any shape).

    ``xs`` must be ascending; ``ys`` may run either way. Exact at the points; outside the
    outermost points the first or last segment is extended.
    """
    x = np.asarray(x, dtype=float)
    k = np.clip(np.searchsorted(xs, x, side="right") - 1, 0, len(xs) - 2)
    x0, x1, y0, y1 = xs[k], xs[k + 1], ys[k], ys[k + 1]
    return np.where(x == x0, y0, np.where(x == x1, y1, y0 + (x - x0) * (y1 - y0) / (x1 - x0)))


def piecewise_inverse(y: ArrayLike, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """The exact inverse of :func:`piecewise_linear` through the same points: ``x`` for ``y``.

    ``ys`` must run strictly one way (up, or down for a reversed servo).
    """
    if ys[-1] < ys[0]:  # reversed: search the commands ascending
        xs, ys = xs[::-1], ys[::-1]
    return piecewise_linear(y, ys, xs)
