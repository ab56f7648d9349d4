"""Forward kinematics of very many configurations of the paper's arm (workspace maps, sampling).

The same entries m11..m34 as :func:`arm5_pin.kinematics.dh.paper_fk`, evaluated in one of two ways:

* ``"numba"`` — a compiled, multi-threaded loop (needs the optional ``numba`` package:
  ``pip install arm5-pin[fast]``); compiled on first use;
* ``"numpy"`` — vectorised numpy on joint-major arrays, with the angle-sum identities
  (c23 = c2 c3 - s2 s3, ...) so that only five sines and cosines are evaluated.

``backend="auto"`` takes numba when it is installed. Both agree with :func:`dh.paper_fk` to
rounding (a test checks it).

Example:
    >>> import numpy as np
    >>> T = fk_batch(np.zeros((3, 5)), backend="numpy")
    >>> T.shape, round(float(T[0, 0, 3]), 6)
    ((3, 4, 4), 0.205)
"""

from __future__ import annotations

import importlib.util
import math
from typing import Literal

import numpy as np

from .dh import PAPER, PaperGeometry

Backend = Literal["auto", "numba", "numpy"]

HAVE_NUMBA = importlib.util.find_spec("numba") is not None
_kernel = None


def _numba_kernel():  # pragma: no cover - compiled
    """Compile (once) the per-configuration loop."""
    global _kernel
    if _kernel is None:
        import numba

        @numba.njit(parallel=True, cache=True)
        def kernel(Q: np.ndarray, out: np.ndarray, d1: float, a2: float, a3: float, d5: float) -> None:
            for k in numba.prange(Q.shape[0]):
                s1, c1 = math.sin(Q[k, 0]), math.cos(Q[k, 0])
                s2, c2 = math.sin(Q[k, 1]), math.cos(Q[k, 1])
                t23 = Q[k, 1] + Q[k, 2]
                t234 = t23 + Q[k, 3]
                s23, c23 = math.sin(t23), math.cos(t23)
                s234, c234 = math.sin(t234), math.cos(t234)
                s5, c5 = math.sin(Q[k, 4]), math.cos(Q[k, 4])
                reach = d5 * s234 + a3 * c23 + a2 * c2
                o = out[k]
                o[0, 0] = c1 * c234 * c5 + s1 * s5
                o[0, 1] = -s5 * c1 * c234 + s1 * c5
                o[0, 2] = c1 * s234
                o[0, 3] = c1 * reach
                o[1, 0] = s1 * c234 * c5 - c1 * s5
                o[1, 1] = -s1 * s5 * c234 - c1 * c5
                o[1, 2] = s1 * s234
                o[1, 3] = s1 * reach
                o[2, 0] = c5 * s234
                o[2, 1] = -s5 * s234
                o[2, 2] = -c234
                o[2, 3] = -d5 * c234 + a3 * s23 + a2 * s2 + d1
                o[3, 0] = 0.0
                o[3, 1] = 0.0
                o[3, 2] = 0.0
                o[3, 3] = 1.0

        _kernel = kernel
    return _kernel


def _fk_numpy(Q: np.ndarray, g: PaperGeometry) -> np.ndarray:
    Qt = np.ascontiguousarray(Q.T)  # joint-major: contiguous rows
    S, C = np.sin(Qt), np.cos(Qt)
    s1, s2, s3, s4, s5 = S
    c1, c2, c3, c4, c5 = C
    c23 = c2 * c3 - s2 * s3
    s23 = s2 * c3 + c2 * s3
    c234 = c23 * c4 - s23 * s4
    s234 = s23 * c4 + c23 * s4
    reach = g.d5 * s234 + g.a3 * c23 + g.a2 * c2
    c1c234, s1c234 = c1 * c234, s1 * c234
    out = np.empty((4, 4, Q.shape[0]))
    out[0, 0] = c1c234 * c5 + s1 * s5
    out[0, 1] = -s5 * c1c234 + s1 * c5
    out[0, 2] = c1 * s234
    out[0, 3] = c1 * reach
    out[1, 0] = s1c234 * c5 - c1 * s5
    out[1, 1] = -s1c234 * s5 - c1 * c5
    out[1, 2] = s1 * s234
    out[1, 3] = s1 * reach
    out[2, 0] = c5 * s234
    out[2, 1] = -s5 * s234
    out[2, 2] = -c234
    out[2, 3] = -g.d5 * c234 + g.a3 * s23 + g.a2 * s2 + g.d1
    out[3, :3] = 0.0
    out[3, 3] = 1.0
    return np.ascontiguousarray(np.moveaxis(out, -1, 0))


def fk_batch(q: np.ndarray, geometry: PaperGeometry = PAPER, backend: Backend = "auto") -> np.ndarray:
    """Poses of ``tool0`` for ``(..., 5)`` joint angles (rad) -> C-contiguous ``(..., 4, 4)`` (m).

    Raises:
        ValueError: ``q`` is not ``(..., 5)``, or ``backend`` is unknown or not installed.
    """
    q = np.asarray(q, dtype=np.float64)
    if q.ndim < 1 or q.shape[-1] != 5:
        raise ValueError(f"q: expected shape (..., 5), got {q.shape}")
    if backend == "auto":
        backend = "numba" if HAVE_NUMBA else "numpy"
    flat = np.ascontiguousarray(q.reshape(-1, 5))
    if backend == "numba":
        if not HAVE_NUMBA:
            raise ValueError("backend: 'numba' needs the numba package (pip install arm5-pin[fast])")
        out = np.empty((flat.shape[0], 4, 4))
        _numba_kernel()(flat, out, geometry.d1, geometry.a2, geometry.a3, geometry.d5)
    elif backend == "numpy":
        out = _fk_numpy(flat, geometry)
    else:
        raise ValueError(f"backend: expected 'auto', 'numba' or 'numpy', got {backend!r}")
    return out.reshape(q.shape[:-1] + (4, 4))
