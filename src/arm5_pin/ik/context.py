"""What :func:`~arm5_pin.ik.solve_ik` needs of an arm, computed once per :class:`~arm5_pin.Arm` and cached.

The solver's own Pinocchio model and ``Data`` (with an approach frame added where the tool's
approach axis is not its z), the joint ranges and which joints turn a full turn, the default seed,
the closed form (:class:`~arm5_pin.ik.analytic.AnalyticIK`, where the chain has the paper's
structure), the reach sphere, and the run templates of the Levenberg-Marquardt kernel
(:mod:`._kernel`, whose ``chain`` a context is).

Example:
    >>> from arm5_pin import Arm
    >>> arm = Arm.default()
    >>> closed_form_solver(arm) is closed_form_solver(arm), default_seed(arm).shape
    (True, (5,))
"""

from __future__ import annotations

import math
import weakref
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..exceptions import ParamsError
from ..kinematics.model import Arm
from ._kernel import RunResult, errors, run, run_state, spec_template, task_spec
from .analytic import AnalyticIK, shift_into
from .frames import approach_frame

if TYPE_CHECKING:  # pragma: no cover
    from .targets import Task

#: Fractions of a joint's range that make the default seed, by position in the chain: the first
#: joint (a yaw) at mid-range, the others cycling through these (generic angles, far from the
#: stretched q = 0, which is singular); a last joint that cannot move the tool's position (a roll)
#: at mid-range again.
SEED_FRACTIONS = (0.6, 0.7, 0.35)
_TWO_PI = 2.0 * math.pi
#: A joint this close (rad) to a limit counts as stopped there.
_AT_LIMIT = 1e-9
#: Smallest share of the turn the joint ranges cover (their product) for free retries (_Context).
_FREE_RETRY = 0.25


def seed_fractions(n: int, roll_last: bool = False) -> np.ndarray:
    """The fractions of each joint range that make the default seed of an ``n``-joint arm.

    Example:
        >>> seed_fractions(5, roll_last=True).tolist(), seed_fractions(3).tolist()
        ([0.5, 0.6, 0.7, 0.35, 0.5], [0.5, 0.6, 0.7])
    """
    out = np.array([0.5] + [SEED_FRACTIONS[k % len(SEED_FRACTIONS)] for k in range(n - 1)])[:n]
    if roll_last and n > 1:
        out[-1] = 0.5
    return out


def default_seed(arm: Arm) -> np.ndarray:
    """The default start of :func:`~arm5_pin.ik.solve_ik` (rad): ``lower + fractions * (upper - lower)``."""
    return _context(arm).default_seed.copy()


class _Context:
    """What the solver needs of an arm, computed once per :class:`Arm` (also the kernel's ``chain``)."""

    def __init__(self, arm: Arm, approach: _Context | None = None) -> None:
        self.arm = arm
        #: The context whose frame is the approach frame (z = the tool's approach axis), for
        #: ``position+axis`` tasks; ``self`` when that axis is the tool's z.
        self.axis_context: _Context = self
        self.approach_rotation = approach_frame(arm.approach_axis)
        if approach is None:
            self.model = arm.model
            self.fid = arm.frame_id(arm.tool_frame)
        else:  # a copy of the model with the approach frame added at the tool frame
            self.model = pin.Model(arm.model)
            tool = self.model.frames[arm.frame_id(arm.tool_frame)]
            placement = tool.placement * pin.SE3(self.approach_rotation, np.zeros(3))
            tool_id = arm.frame_id(arm.tool_frame)
            name = f"{arm.tool_frame}_approach"
            frame = pin.Frame(name, tool.parentJoint, tool_id, placement, pin.FrameType.OP_FRAME)
            self.fid = self.model.addFrame(frame)
        self.data = self.model.createData()  # the solver's own Data: arm.data stays untouched
        self.n = arm.nq
        self.names: list[str] = list(arm.joint_names)
        self.lower = np.asarray(arm.lower, dtype=float).copy()
        self.upper = np.asarray(arm.upper, dtype=float).copy()
        revolute = np.array([t == "revolute" for t in arm.joint_types])
        #: Revolute joints whose range spans a full turn: every angle has a representative within
        #: it, so runs leave them unbounded and wrap them back (see :meth:`wrap`).
        self.wide = revolute & (self.upper - self.lower >= _TWO_PI - 1e-12)
        self.wide_joints = [(int(j), float(self.lower[j]), float(self.upper[j])) for j in np.flatnonzero(self.wide)]
        self.revolute = revolute
        #: Whether a run that stops at a limit is worth repeating without limits: an answer found
        #: without them, wrapped by whole turns, lands within the limits about as often as the
        #: ranges cover the turn (the product over the joints, a prismatic joint counting 1/2):
        #: worth it where that is at least _FREE_RETRY (+-160 deg joints), not on a Panda (0.12).
        cover = np.where(revolute, np.minimum((self.upper - self.lower) / _TWO_PI, 1.0), 0.5)
        self.free_retry = bool(np.prod(cover) >= _FREE_RETRY)
        self.default_seed = self._seed(seed_fractions(self.n))
        lo_run = np.where(self.wide, -1e9, self.lower)
        hi_run = np.where(self.wide, 1e9, self.upper)
        self.spec_template = spec_template(lo_run, hi_run)
        # without limits: to tell "out of reach" from "reachable only outside the limits"
        self.free_template = spec_template(np.full(self.n, -1e9), np.full(self.n, 1e9))
        self.error_buffers = (np.zeros((6, self.n)), run_state(self.n))  # see _kernel.errors
        self.empty = np.empty((0, self.n))  # no configuration (never written into)
        self.restart_units: dict[int, np.ndarray] = {}  # seed -> draws, see _restart_units
        self.start_key = b""  # q.tobytes() of the last run's start, see _kernel.start_kinematics
        self.start_kinematics: tuple[np.ndarray, np.ndarray] = (np.empty((6, 0)), np.empty((4, 4)))
        if approach is not None:
            self.analytic, self.why_no_closed_form = approach.analytic, approach.why_no_closed_form
        else:
            try:
                self.analytic: AnalyticIK | None = AnalyticIK(arm)
                self.why_no_closed_form = ""
            except ParamsError as exc:
                self.analytic = None
                self.why_no_closed_form = str(exc)
        #: The closed form solves positions and approach axes too (not only poses).
        self.axis_closed_form = self.analytic is not None and self.analytic.axis_closed_form
        #: The arm is the paper's own form: a target beyond reach is answered by the stretched arm.
        self.stretch = self.analytic is not None and self.analytic.identity
        if self.stretch:
            g = self.analytic.geometry  # type: ignore[union-attr]
            self.centre = np.array([0.0, 0.0, g.d1])
            self.reach = g.a2 + g.a3 + g.d5
        elif self.analytic is not None:
            self.centre = self.analytic.centre.copy()
            self.reach = min(self.analytic.max_reach_bound, arm.reach + float(np.linalg.norm(self.centre)))
        else:
            self.centre = np.zeros(3)
            self.reach = arm.reach
        self.centre_xyz = tuple(self.centre.tolist())  # the same, as floats for math.dist
        if approach is None and not np.allclose(self.approach_rotation, np.eye(3), atol=1e-15):
            self.axis_context = _Context(arm, approach=self)

    def _seed(self, fractions: np.ndarray) -> np.ndarray:
        """The default seed: ``fractions`` of the ranges, the last joint mid-range if it is a roll."""
        q = self.lower + (self.upper - self.lower) * fractions
        J = pin.computeFrameJacobian(self.model, self.data, q, self.fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        Jv = (J if J.ndim == 2 else J[:, None])[:3]
        if float(np.linalg.norm(Jv[:, -1])) < 1e-9:  # the last joint turns the tool about itself
            q = self.lower + (self.upper - self.lower) * seed_fractions(self.n, roll_last=True)
        return q

    def none(self) -> np.ndarray:
        """No configuration: ``(0, n)``."""
        return np.empty((0, self.n))

    def clip(self, q: np.ndarray) -> np.ndarray:
        """A copy of ``q`` (rad) clipped into the joint limits."""
        return np.minimum(np.maximum(q, self.lower), self.upper)

    def wrap(self, q: np.ndarray) -> np.ndarray:
        """``q`` with its wide joints (a full turn of range) moved into their ranges by multiples
        of 2 pi (in place; the kernel's hook, see :func:`~arm5_pin.ik._kernel.run`)."""
        for j, lo, hi in self.wide_joints:  # (a loop over a few floats: cheaper than numpy here)
            v = q[j]
            if v < lo:
                q[j] = min(v + _TWO_PI * math.ceil((lo - v) / _TWO_PI), hi)
            elif v > hi:
                q[j] = max(v - _TWO_PI * math.ceil((v - hi) / _TWO_PI), lo)
        return q

    def wrap_all(self, q: np.ndarray) -> tuple[np.ndarray, bool]:
        """A copy of ``q`` with every revolute joint outside its range turned into it by the fewest
        multiples of 2 pi where it fits (:func:`~arm5_pin.ik.analytic.shift_into`), and whether all
        of ``q`` then lies within the limits."""
        w, inside = shift_into(q, self.lower, self.upper, 1e-12, self.revolute)
        return w, bool(inside)

    def at_limit(self, q: np.ndarray) -> bool:
        """Whether a joint that has limits in a run sits at one of them."""
        bounded = ~self.wide
        return bool(np.any(bounded & ((q <= self.lower + _AT_LIMIT) | (q >= self.upper - _AT_LIMIT))))

    def excess(self, q: np.ndarray) -> np.ndarray:
        """How far (rad or m) each joint of ``q`` lies outside its limits (0 within)."""
        return np.maximum(self.lower - q, 0.0) + np.maximum(q - self.upper, 0.0)

    def run(self, q: np.ndarray, task: Task, max_iterations: int, free: bool = False) -> RunResult:
        """One DLS run from a copy of ``q`` (within the limits, or without any with ``free``)."""
        template = self.free_template if free else self.spec_template
        return run(self, q.copy(), task_spec(template, task, max_iterations))

    def errors(self, q: np.ndarray, task: Task) -> tuple[float, float, float]:
        """(position error m, orientation error rad, cost) of ``q``."""
        return errors(self, q, task, self.error_buffers)

    def meets(self, q: np.ndarray, task: Task) -> tuple[bool, float, float]:
        """(whether ``q`` meets the task within its tolerances, position error m, orientation error rad)."""
        pe, oe, _ = self.errors(q, task)
        return pe <= task.tol_p and oe <= task.tol_o, pe, oe


class _Free:
    """The kernel's ``chain`` for runs without limits: the context's model, no wrapping in the run."""

    def __init__(self, ctx: _Context) -> None:
        self.model, self.data, self.fid = ctx.model, ctx.data, ctx.fid
        self.start_key = b""
        self.start_kinematics = ctx.start_kinematics

    @staticmethod
    def wrap(q: np.ndarray) -> np.ndarray:
        return q


_CONTEXTS: weakref.WeakKeyDictionary[Arm, _Context] = weakref.WeakKeyDictionary()


def _context(arm: Arm) -> _Context:
    ctx = _CONTEXTS.get(arm)
    if ctx is None:
        ctx = _CONTEXTS[arm] = _Context(arm)
    return ctx


def closed_form_solver(arm: Arm) -> AnalyticIK | None:
    """The (cached) :class:`AnalyticIK` of ``arm``, or None if its chain lacks the paper's structure."""
    return _context(arm).analytic


__all__ = ["SEED_FRACTIONS", "closed_form_solver", "default_seed", "seed_fractions"]
