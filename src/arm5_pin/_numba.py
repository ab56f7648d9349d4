"""Optional numba: one decorator for code that runs compiled when numba is installed.

Kernels of the package (the Levenberg-Marquardt iteration of the IK, the closed form, the
paper's batched forward kinematics) are written once, on scalars and plain loops, and
decorated with :func:`jit`. With numba installed (the ``fast`` extra, part of ``dev``) they are
compiled on first use (and cached on disk); without it :func:`jit` returns the function itself,
which then runs as plain Python/numpy with the same results, only slower. :data:`prange` is
numba's parallel range, or :func:`range`.

Example:
    >>> from arm5_pin.kinematics.dh import _paper_poses   # written once with @jit(parallel=True)
    >>> ENABLED == hasattr(_paper_poses, "py_func")        # a numba dispatcher, or the plain function
    True
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

try:
    import numba as _numba
except ImportError:  # pragma: no cover - exercised by tests/ik/test_without_numba.py in a subprocess
    _numba = None

#: Whether :func:`jit` compiles (numba is installed) or returns the plain function.
ENABLED: bool = _numba is not None

prange = _numba.prange if _numba is not None else range


def jit(fn: F | None = None, *, parallel: bool = False, **options: Any) -> Any:
    """``numba.njit(cache=True, nogil=True)`` (with ``parallel`` loops over :data:`prange`), or no-op.

    Use as ``@jit`` or ``@jit(parallel=True)``. Further keyword ``options`` go to ``numba.njit``
    as they are (e.g. ``fastmath=True, error_model="numpy", inline="always"``) and override the
    defaults (``nogil=False`` keeps the GIL); without numba they are ignored.
    """
    flags = {"cache": True, "nogil": True, "parallel": parallel, **options}

    def wrap(f: F) -> F:
        if _numba is None:
            return f
        return _numba.njit(**flags)(f)

    return wrap(fn) if fn is not None else wrap


__all__ = ["ENABLED", "jit", "prange"]
