"""Why :func:`~arm5_pin.ik.solve_ik` found no answer: the status of a failed search, from what was measured.

Each status is backed by a measurement, never a cause the errors contradict: ``joint_limits``
(runs without limits meet the target outside them; the message names the joints, by the arm's own
names, and by how much they exceed), ``orientation_unreachable`` (a configuration within the limits
meets the position, none the orientation too), ``max_iterations`` (the budget ended the run that
came nearest while it was still improving), ``unreachable`` (no run meets the position, even
without the limits). An answer found here after all (one that wraps into the limits) is returned
as converged.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

import numpy as np

from ._kernel import run, task_spec
from .context import _Free
from .result import IKResult, IKStatus, Mode

if TYPE_CHECKING:  # pragma: no cover
    from .context import _Context
    from .solve import _Search
    from .targets import Task

log = logging.getLogger("arm5_pin.ik.solve")


def failure(s: _Search) -> IKResult:
    """The answer of a search whose runs all failed: the best compromise, its status backed by what was measured."""
    best = s.ev.best
    assert best is not None
    status, why = diagnose(s)
    if status is IKStatus.CONVERGED:  # the diagnosis found an answer after all (a wrapped one)
        return s._converged(*why)  # type: ignore[misc]
    q, pe, oe = best.q, best.position_error, best.orientation_error
    msg = (
        f"{why}; best answer: position error {pe:.3g} m, orientation error {oe:.3g} rad "
        f"({math.degrees(oe):.3g} deg) after {s.runs} runs, {s.iterations} iterations"
    )
    log.debug("solve_ik: %s", msg)
    return IKResult(
        q=q,
        status=status,
        iterations=s.iterations,
        restarts=max(s.runs - 1, 0),
        position_error=pe,
        orientation_error=oe,
        message=msg,
        mode=s.mode,
        axis_error=s.axis_err,
    )


def diagnose(s: _Search) -> tuple[IKStatus, object]:
    """Say why no run converged, from what was measured (never a cause the errors contradict)."""
    ctx, task, ev = s.ctx, s.task, s.ev
    budget = max(s.max_iterations, 100)
    found = outside(s, task, budget)
    if isinstance(found, tuple):
        return IKStatus.CONVERGED, found
    # the budget ended the run that came nearest while it was still improving
    cut = ev.best is not None and ev.best.exhausted and not s._settled()
    if found is not None:
        if cut:
            return IKStatus.MAX_ITERATIONS, (
                "no run converged within the iteration budget (an answer outside the limits meets the "
                f"target: {excess_text(s.ctx, found)})"
            )
        return IKStatus.JOINT_LIMITS, limits_message(s, found, "the target")
    if task.mode is not Mode.POSITION:
        pos_task = task.position_only()
        reach = ev.position_q is not None or ctx.run(ev.best.q, pos_task, budget).converged
        if reach:
            if cut:
                return IKStatus.MAX_ITERATIONS, "no run converged within the iteration budget"
            if s.use_cf and s.axis_err > task.tol_o:
                return (
                    IKStatus.ORIENTATION_UNREACHABLE,
                    f"orientation out of reach: the approach axis is {s.axis_err:.6g} rad "
                    f"({math.degrees(s.axis_err):.4g} deg) out of the vertical plane through the base "
                    "axis and the tool position, the only approaches this arm can have there",
                )
            return (
                IKStatus.ORIENTATION_UNREACHABLE,
                "the position is reachable but not with this orientation (weighted least-squares answer)",
            )
        found = outside(s, pos_task, budget)
        if isinstance(found, tuple):  # the position within the limits after all: not the task
            return IKStatus.ORIENTATION_UNREACHABLE, "the position is reachable but not with this orientation"
        if found is not None and not cut:
            return IKStatus.JOINT_LIMITS, limits_message(s, found, "the position")
    if cut:
        return IKStatus.MAX_ITERATIONS, "no run converged within the iteration budget"
    if task.mode is Mode.POSITION:
        return IKStatus.UNREACHABLE, "the tool position is out of reach"
    return IKStatus.UNREACHABLE, "the tool position is out of reach (with or without the orientation)"


def outside(s: _Search, task: Task, budget: int) -> np.ndarray | tuple | None:
    """A configuration outside the limits that meets ``task`` (free runs from the best answer,
    the closed form's branches and two fixed seeds, unless the search already found one); a
    tuple (q, pe, oe) if one wraps into the limits after all; None if none is found."""
    ctx, ev = s.ctx, s.ev
    full = task is s.task
    if full and ev.outside:
        return min(ev.outside, key=lambda q: float(ctx.excess(q).sum()))
    starts = [ev.best.q, *s.cf_out]
    if task.mode is Mode.POSITION or not full:
        starts += [ctx.default_seed, ctx.lower + 0.25 * (ctx.upper - ctx.lower)]
    chain = _Free(ctx)
    spec = task_spec(ctx.free_template, task, budget)
    found = []
    for qs in starts:
        r = run(chain, qs.copy(), spec)
        if not r.converged:
            continue
        q, inside = ctx.wrap_all(r.q)
        if inside:
            ok, pe, oe = ctx.meets(q, s.task)
            if ok:
                return (q, pe, oe)
            if not full:
                return (q, pe, oe)
            continue
        found.append(q)
        if full:
            break
    if not found:
        return None
    return min(found, key=lambda q: float(ctx.excess(q).sum()))


def excess_text(ctx: _Context, q: np.ndarray) -> str:
    """The joints of ``q`` outside their limits, by the arm's names: "wrist_roll by 23 deg (above
    its upper limit), ..."."""
    over = ctx.excess(q)
    parts = []
    for j in np.flatnonzero(over > 1e-9):
        side = "below its lower" if q[j] < ctx.lower[j] else "above its upper"
        size = f"{math.degrees(over[j]):.3g} deg" if ctx.revolute[j] else f"{over[j]:.3g} m"
        parts.append(f"{ctx.names[j]} by {size} ({side} limit)")
    return ", ".join(parts)


def limits_message(s: _Search, q: np.ndarray, what: str) -> str:
    """``joint_limits``: proven where the closed form has every answer, else what was found."""
    if s._settled():
        lead = f"{what} is reachable only outside the joint limits"
    else:
        lead = f"{what} is reachable outside the joint limits, no answer within them was found"
    return f"{lead}: the nearest such answer exceeds {excess_text(s.ctx, q)}"
