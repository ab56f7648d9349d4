"""IK answers that must also be collision-free or holdable: every answer the closed form and DLS runs find.

:func:`~arm5_pin.ik.solve_ik` with ``checker=`` (a :class:`~arm5_pin.collision.CollisionQuery`;
``ik`` does not import ``collision``) or on an arm whose description has servo models comes here:
when its first answer collides (or the servos cannot hold it against gravity), every closed-form
branch and DLS runs from further seeds are tried (:func:`ik_candidates`) and the nearest answer
that passes is returned; otherwise the status says why (``collision``, ``torque_limit``).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin

from .._deprecation import renamed
from .._query import CollisionQuery, as_query, free_rows
from ..kinematics.model import Arm
from .context import closed_form_solver
from .result import IKInputError, IKResult, IKStatus, Mode


def _check_checker(arm: Arm, checker: object) -> None:
    as_query(checker, "checker", IKInputError)
    if getattr(checker, "arm", arm) is not arm:
        raise IKInputError("checker", "was built for another arm")


@renamed(q_ref="q0")
def ik_candidates(
    arm: Arm, target: object, mode: Mode | str = "pose", q0: object = None, seeds: int = 4, **kwargs: object
) -> np.ndarray:
    """Every IK answer for ``target`` found by the closed form's branches and DLS runs from several seeds.

    The closed-form branches (when the arm has the paper's structure, in ``pose`` and
    ``position+axis`` modes) are each refined by DLS; then DLS runs start from ``q0`` (rad) and
    from ``seeds`` further configurations drawn deterministically within the limits. Answers are
    within the joint limits, deduplicated (1e-6 rad) and sorted by distance to ``q0`` (``q_ref``
    is its deprecated name).

    Returns:
        ``(k, n)`` joint angles (rad), k >= 0.
    """
    from .solve import solve_ik

    mode = Mode.parse(mode)
    ref = arm.neutral() if q0 is None else arm.check_q(q0, field="q0")
    kwargs = {k: v for k, v in kwargs.items() if k not in ("closed_form", "seed")}
    found: list[np.ndarray] = []
    solver = closed_form_solver(arm)
    T = None if isinstance(target, pin.SE3) else np.asarray(target, dtype=float)
    if isinstance(target, pin.SE3):
        T = target.homogeneous
    closed = solver is not None and (mode is Mode.POSE or (mode is Mode.AXIS and solver.axis_closed_form))
    if closed and T.shape == (4, 4) and kwargs.get("roll") is None:
        if mode is Mode.POSE:
            sols = solver.solve_pose(T, q0=ref)
        else:
            a = T[:3, :3] @ arm.approach_axis if kwargs.get("approach") is None else kwargs["approach"]
            sols = solver.solve(T[:3, 3], np.asarray(a, dtype=float), q0=ref)
        for q in sols:
            r = solve_ik(arm, target, mode, q, **{**kwargs, "max_restarts": 0})
            if r.success and np.allclose(r.q, q, atol=1e-6):
                found.append(r.q)
    starts = [ref, *(arm.lower + (arm.upper - arm.lower) * np.random.default_rng(0).random((int(seeds), arm.nq)))]
    for k, start in enumerate(starts):
        r = solve_ik(arm, target, mode, start, seed=k, **kwargs)
        if r.success:
            found.append(r.q)
    out: list[np.ndarray] = []
    for q in found:
        if not any(np.allclose(q, p, atol=1e-6) for p in out):
            out.append(q)
    out.sort(key=lambda q: float(np.linalg.norm(q - ref)))
    return np.array(out).reshape(-1, arm.nq)


def _solve_free(
    arm: Arm, target: object, mode: Mode | str, q0: object, checker: CollisionQuery, kwargs: dict
) -> IKResult:
    """:func:`~arm5_pin.ik.solve_ik` whose answer must also be collision-free in ``checker``."""
    from .solve import solve_ik

    _check_checker(arm, checker)
    r = solve_ik(arm, target, mode, q0, **kwargs)
    if not r.success:
        return r
    if not checker.in_collision(r.q):
        return r
    ref = r.q if q0 is None else arm.check_q(q0, field="q0")
    cands = ik_candidates(arm, target, mode, ref, **kwargs)
    if len(cands) == 0:
        cands = r.q[None]
    free, hit = free_rows(checker, cands)
    if len(free):
        msg = f"{r.message}; collision-free answer ({int(hit.sum())} of {len(cands)} answers collide)"
        return replace(r, q=free[0], message=msg)
    report = checker.check(cands[0])
    contact = report.contacts[0] if report.contacts else None
    msg = f"the target is reachable only in collision ({len(cands)} answers tried): {contact}"
    return replace(r, q=cands[0], status=IKStatus.COLLISION, message=msg, contact=contact)


def _solve_holdable(arm: Arm, target: object, mode: Mode | str, q0: object, checker: object, kwargs: dict) -> IKResult:
    """:func:`~arm5_pin.ik.solve_ik` whose answer the servos must also hold (status ``torque_limit`` otherwise)."""
    from ..dynamics.check import check_pose
    from .solve import solve_ik

    kwargs = {**kwargs, "ignore_torque": True}
    r = solve_ik(arm, target, mode, q0, checker=checker, **kwargs)
    if not r.success:
        return r
    report = check_pose(arm, r.q)
    if report.success:
        return r
    ref = r.q if q0 is None else arm.check_q(q0, field="q0")
    cands = ik_candidates(arm, target, mode, ref, **kwargs)
    for q in cands:
        if check_pose(arm, q).success and (checker is None or not checker.in_collision(q)):
            msg = f"{r.message}; an answer the servos can hold ({report.worst_joint} cannot hold the nearest)"
            return replace(r, q=q, message=msg)
    msg = f"the target is reachable, not holdable ({len(cands)} answers tried): {report.summary()}"
    return replace(r, status=IKStatus.TORQUE_LIMIT, message=msg)


__all__ = ["ik_candidates"]
