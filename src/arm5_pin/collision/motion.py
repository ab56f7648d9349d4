"""Motions checked continuously, and collision-free IK answers.

:func:`check_motion` walks a timed trajectory or a joint path by conservative advancement: at
each point it takes the exact clearance d (coal's minimum distance over the checked pairs) and
steps on by as much as the arm can move without covering d. No point of the arm moves more than
sum_j R_j |dq_j| (R_j: the farthest shape surface from joint j along the chain, see
:attr:`~arm5_pin.collision.spheres.SphereChecker.reach`), so for a joint path the step is
d / sum_j R_j |q_b - q_a|_j of the segment, and for a trajectory d / sum_j R_j V_j with V_j the
peak speed of joint j (taken from the trajectory's samples at 1 kHz, raised by its peak
acceleration times the sampling step). Nothing thinner than the clearance can be stepped over;
a clearance under ``tol`` counts as contact.

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> from arm5_pin.collision import CollisionChecker, Scene, check_motion
    >>> arm = Arm.default()
    >>> scene = Scene()
    >>> scene.add_box("wall", (0.01, 0.4, 0.4), (0.0, 0.25, 0.3))
    >>> checker = CollisionChecker(arm, scene)
    >>> path = np.radians([[0, 90, 0, 0, 90], [180, 90, 0, 0, 90]])
    >>> report = check_motion(path, checker)
    >>> report.status, report.contact.b
    (<CollisionStatus.COLLISION: 'collision'>, 'wall')
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

from .. import _validate as v
from .._deprecation import renamed, renamed_attribute
from ..ik.solve import ik_candidates  # re-exported: the candidates live with the IK
from .errors import CollisionInputError
from .query import CollisionQuery, CollisionStatus, Contact, as_query, free_rows

if TYPE_CHECKING:  # the checker imports this module (typing only: no import at run time)
    from .checker import CollisionChecker

#: Clearance (m) under which two shapes count as touching.
TOLERANCE = 1e-4


@dataclass(kw_only=True)
class MotionReport:
    """What :func:`check_motion` found (built by keyword).

    Attributes:
        status: :class:`~arm5_pin.collision.query.CollisionStatus`: ``free`` when no collision
            along the whole motion, else ``collision``.
        time: Time (s) of the first collision for a trajectory; for a path, the path parameter
            (segment index + fraction along it). None when free.
        q: The configuration (rad) of the first collision, or None.
        contact: The pair that collides there (names of links or objects), or None.
        min_clearance: Smallest clearance (m) seen along the motion (<= 0 at a collision).
        checks: Distance queries made.
        success: ``status`` is ``free`` (derived); ``free`` is its old name.
    """

    status: CollisionStatus
    time: float | None = None
    q: np.ndarray | None = None
    contact: Contact | None = None
    min_clearance: float = math.inf
    checks: int = 0

    @property
    def success(self) -> bool:
        """No collision along the whole motion (``status`` is ``free``)."""
        return self.status is CollisionStatus.FREE

    free = renamed_attribute("success")

    def __str__(self) -> str:
        if self.success:
            return f"free (clearance >= {self.min_clearance * 1e3:.1f} mm, {self.checks} checks)"
        return f"collision {self.contact} at {self.time:.4f} ({self.checks} checks)"


def _contact_at(checker: CollisionChecker, q: np.ndarray) -> Contact:
    report = checker.check(q)
    if report.contacts:
        return report.contacts[0]
    return checker.distance(q).closest  # within the tolerance but not overlapping


def _collides(time: float, q: np.ndarray, checker: CollisionChecker, lowest: float, checks: int) -> MotionReport:
    contact = _contact_at(checker, q)
    return MotionReport(
        status=CollisionStatus.COLLISION, time=time, q=q, contact=contact, min_clearance=lowest, checks=checks
    )


def sweep_free(path: np.ndarray, checker: CollisionChecker, margin: float) -> tuple[bool, int]:
    """A quick exact test that a joint path is free by at least ``margin`` (m) everywhere (coal).

    Samples each segment so that no point moves more than ``2 * margin`` between samples and
    runs coal's collision test with the security margin ``margin`` at each: if none reports a
    collision, every point of the motion is free (within ``margin`` of a sample that is clear by
    ``margin``). A False answer only means "closer than the margin somewhere": decide that with
    :func:`check_motion`. Returns ``(free, samples checked)``.
    """
    import pinocchio as pin

    margin = v.positive(margin, "margin", error=CollisionInputError, unit="m")
    reach = checker.spheres.reach
    model, data, gm, gd = checker.model, checker.data, checker.geometry_model, checker.geometry_data
    requests = list(gd.collisionRequests)
    old = [r.security_margin for r in requests]
    for r in requests:
        r.security_margin = margin
    checks = 0
    try:
        if len(path) == 1:
            checks += 1
            return not pin.computeCollisions(model, data, gm, gd, path[0], True), checks
        for qa, qb in zip(path[:-1], path[1:], strict=True):
            k = max(1, math.ceil(float(np.abs(qb - qa) @ reach) / (2.0 * margin)))
            for s in np.arange(k + 1) / k:
                checks += 1
                if pin.computeCollisions(model, data, gm, gd, qa + s * (qb - qa), True):
                    return False, checks
    finally:
        for r, m in zip(requests, old, strict=True):
            r.security_margin = m
    return True, checks


@renamed(tolerance="tol")
def check_motion(motion: object, checker: CollisionChecker, tol: float = TOLERANCE) -> MotionReport:
    """Check a trajectory (``duration`` and ``sample(t)``) or a joint path ``(K, n)`` continuously.

    Args:
        motion: A trajectory of :mod:`arm5_pin.trajectory`, or waypoints (rad) joined by straight
            joint-space segments.
        checker: The :class:`CollisionChecker` (arm and scene).
        tol: Clearance (m) that counts as contact (also bounds the smallest step); ``tolerance``
            is its deprecated name.

    Returns:
        :class:`MotionReport` with the first collision (time, configuration, pair).

    Raises:
        CollisionInputError: A path of the wrong shape, or a bad tolerance.
    """
    tol = v.positive(tol, "tol", error=CollisionInputError, unit="m")
    reach = checker.spheres.reach
    if hasattr(motion, "sample") and hasattr(motion, "duration"):
        return _check_trajectory(motion, checker, reach, tol)
    path = v.array(motion, "motion", error=CollisionInputError)
    if path.ndim != 2 or path.shape[1] != checker.nq or len(path) < 1:
        raise CollisionInputError(
            "motion", f"expected a trajectory or a (K, {checker.nq}) path, got shape {path.shape}"
        )
    checks, lowest = 0, math.inf
    for k in range(max(1, len(path) - 1)):
        qa = path[k]
        qb = path[k + 1] if len(path) > 1 else qa
        rate = float(np.abs(qb - qa) @ reach)  # m per unit of the segment parameter
        s = 0.0
        while True:
            q = qa + s * (qb - qa)
            d = checker.clearance(q)
            checks += 1
            lowest = min(lowest, d)
            if d <= tol:
                return _collides(k + s, q, checker, lowest, checks)
            if s >= 1.0 or rate == 0.0:
                break
            s = min(1.0, s + d / rate)
    return MotionReport(status=CollisionStatus.FREE, min_clearance=lowest, checks=checks)


def _check_trajectory(traj, checker: CollisionChecker, reach: np.ndarray, tol: float) -> MotionReport:
    T = float(traj.duration)
    n_grid = max(2, int(math.ceil(T * 1000.0)) + 1)
    grid = np.linspace(0.0, T, n_grid)
    smp = traj.sample(grid)
    h = T / (n_grid - 1)
    V = np.max(np.abs(smp.qd), axis=0) + np.max(np.abs(smp.qdd), axis=0) * h
    rate = float(V @ reach)  # m/s
    checks, lowest, t = 0, math.inf, 0.0
    while True:
        q = np.asarray(traj.sample(np.array([t])).q[0], dtype=float)
        d = checker.clearance(q)
        checks += 1
        lowest = min(lowest, d)
        if d <= tol:
            return _collides(t, q, checker, lowest, checks)
        if t >= T or rate == 0.0:
            break
        t = min(T, t + d / rate)
    return MotionReport(status=CollisionStatus.FREE, min_clearance=lowest, checks=checks)


class IKFilterStatus(StrEnum):
    """How :func:`filter_ik` ended (a ``str``: ``IKFilterStatus.OK == "ok"``).

    ``OK``: at least one collision-free answer. ``COLLISION``: reachable, but only in collision.
    ``UNREACHABLE``: the IK found no answer at all.
    """

    OK = "ok"
    COLLISION = "collision"
    UNREACHABLE = "unreachable"


@dataclass(kw_only=True)
class IKFilterResult:
    """The collision-free IK answers for one target (see :func:`filter_ik`; built by keyword).

    Attributes:
        status: :class:`IKFilterStatus`: ``ok`` (at least one free answer), ``collision``
            (reachable, but only in collision: ``contact`` names the pair of the nearest answer)
            or ``unreachable``.
        q: The free answer nearest to ``q0``, or None.
        solutions: ``(k, n)`` free answers, nearest first.
        contact: For ``collision``, a pair that collides.
        candidates: Answers the IK produced before filtering.
        success: ``status`` is ``ok`` (derived).
    """

    status: IKFilterStatus
    q: np.ndarray | None
    solutions: np.ndarray
    contact: Contact | None = None
    candidates: int = 0

    @property
    def success(self) -> bool:
        """At least one collision-free answer (``status`` is ``ok``)."""
        return self.status is IKFilterStatus.OK


@renamed(q_ref="q0")
def filter_ik(
    arm, target: object, checker: CollisionQuery, mode: str = "pose", q0: object = None, seeds: int = 4
) -> IKFilterResult:
    """The collision-free IK answers for a tool ``target`` (``mode`` as in ``solve_ik``), nearest ``q0`` first.

    Every closed-form branch is tried, then DLS runs (see :func:`ik_candidates`); the answers that
    are not free (:func:`~arm5_pin.collision.query.free_rows`) are dropped; ``contact`` is a
    colliding pair of the nearest answer. ``q_ref`` is the deprecated name of ``q0`` (rad).

    Raises:
        CollisionInputError: ``checker`` is no :class:`~arm5_pin.collision.query.CollisionQuery`.
    """
    checker = as_query(checker, "checker", CollisionInputError)
    cands = ik_candidates(arm, target, mode, q0, seeds)
    if len(cands) == 0:
        return IKFilterResult(status=IKFilterStatus.UNREACHABLE, q=None, solutions=cands)
    free, _ = free_rows(checker, cands)
    if len(free) == 0:
        contact = checker.check(cands[0]).contacts[0]
        return IKFilterResult(
            status=IKFilterStatus.COLLISION, q=None, solutions=free, contact=contact, candidates=len(cands)
        )
    return IKFilterResult(status=IKFilterStatus.OK, q=free[0], solutions=free, candidates=len(cands))
