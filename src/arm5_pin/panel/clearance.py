"""The panel's collision adapters: the collision callable, the clearance a jog slows down by,
the colliding links of a refused configuration.

:class:`Clearance` is the part of :class:`~arm5_pin.panel.controller.PanelController` that asks
the scene: with a :class:`~arm5_pin.collision.CollisionQuery` (``checker``) or any collision
callable ``is_free(q) -> bool``, every target (:meth:`Clearance.check_q`), the whole way of a
joint move (:meth:`Clearance._target_path`) and every setpoint are checked, one check at a time
(a checker's data is not thread-safe). A configuration in collision is refused
(:meth:`Clearance._refuse`): it is kept in ``collision`` with the links the checker names, for
the page to draw in red.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _query, _validate
from .._query import CollisionQuery, as_query
from .errors import PanelError, PanelInputError

__all__ = ["Clearance"]


@dataclass
class _JogScene:
    """The scene as :class:`~arm5_pin.motion.jog.JogController` asks for it."""

    is_free: Callable[[np.ndarray], bool]
    distance: Callable[[np.ndarray], float]


class Clearance:
    """The collision checks of :class:`~arm5_pin.panel.controller.PanelController` (see the
    module docstring)."""

    def _setup_clearance(self, checker: CollisionQuery | None, is_free: Callable[[np.ndarray], bool] | None) -> None:
        """Keep ``checker`` (checked) and the collision callable (``is_free``, else the checker's
        free), each check under one lock; the scene a jog asks; no refused configuration yet."""
        self.checker = None if checker is None else as_query(checker, "checker", PanelInputError)
        self._check_lock = threading.Lock()  # a checker's data is not thread-safe
        if is_free is None and checker is not None:
            is_free = lambda q: _query.is_free(self.checker, q)  # noqa: E731
        self.is_free: Callable[[np.ndarray], bool] | None = None
        if is_free is not None:
            free = is_free

            def checked(q: np.ndarray) -> bool:
                with self._check_lock:
                    return bool(free(q))

            self.is_free = checked
        #: What the jog asks of the scene: is_free, and with a checker the clearance (it slows
        #: down an approach, motion.jog.JogController).
        self._jog_scene: Any = self.is_free
        if checker is not None and self.is_free is not None:
            self._jog_scene = _JogScene(self.is_free, self._clearance)
        #: The last configuration refused for a collision: ``{"q", "links", "what"}`` (or None).
        self.collision: dict[str, Any] | None = None

    def check_q(self, q: object, field_name: str = "q") -> np.ndarray:
        """``q`` (rad) checked as the driver checks it (joint ranges, finite) and by ``is_free``.

        Raises:
            ServoRangeError: Outside a joint range or not finite.
            PanelError: In collision.
        """
        v = _validate.vector(q, field_name, self.n, error=PanelInputError)  # numbers only: no "0.5", no true
        a = self.limits.check(v, field=field_name)
        if self.is_free is not None and not self.is_free(a):
            self._refuse(a, f"{field_name}: the configuration is in collision")
        return a

    def _clearance(self, q: np.ndarray) -> float:
        with self._check_lock:
            return float(self.checker.distance(q).distance)

    def _collision_links(self, q: np.ndarray) -> list[list[str]]:
        if self.checker is None:
            return []
        with self._check_lock:
            report = self.checker.check(q)
        return [list(pair) for pair in report.links]

    def _refuse(self, q: np.ndarray, what: str) -> None:
        """Keep ``q`` as the refused configuration (with its colliding links) and raise ``what``."""
        links = self._collision_links(q)
        with self._lock:
            self.collision = {"q": np.asarray(q, dtype=float).tolist(), "links": links, "what": what}
        pairs = ", ".join(f"{a} / {b}" for a, b in links)
        self._event(what + (f" ({pairs})" if pairs else ""))
        raise PanelError(what + (f" ({pairs})" if pairs else ""))

    def _target_path(self, q0: np.ndarray, target: np.ndarray) -> np.ndarray:
        """The setpoints a ``target`` motion will send from ``q0`` (each joint at its speed)."""
        step = self._pace.step
        n = int(np.ceil(np.max(np.abs(target - q0) / step))) if np.any(target != q0) else 0
        out = [q0]
        q = q0.copy()
        for _ in range(n):
            q = q + np.clip(target - q, -step, step)
            out.append(q.copy())
        return np.array(out)
