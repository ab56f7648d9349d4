"""The panel's motions: each gives the next setpoint, one control period at a time.

A motion knows nothing of the hardware: the controller asks it for the setpoint that follows
the commanded pose (:meth:`Motion.next_setpoint`), checks it and sends it. ``None`` ends the
motion (or, for a paused one, holds). A motion that ends early for a reason the page should
see sets :attr:`Motion.fault`; what the page should hear meanwhile (a program's next pass, a
placeholder step) goes to :attr:`Motion.events`.

* :class:`TargetMotion`: the joints go to a target, each at ``speed`` times its speed limit;
* :class:`JogMotion`: the tool moves along axes of the base or tool frame through the key-jog
  logic (:class:`~arm5_pin.motion.jog.JogController`), while held or for a step of a length;
* :class:`TrajectoryMotion`: planned samples (a move to an IK target, a program), one per period.

Example:
    >>> import numpy as np
    >>> pace = Pace(velocity_limit=np.array([1.0, 2.0]), dt=0.1, speed=0.5)
    >>> m = TargetMotion(target=np.array([0.1, 0.0]), pace=pace)
    >>> m.next_setpoint(np.zeros(2), now=0.0).round(3).tolist()
    [0.05, 0.0]
    >>> m.next_setpoint(np.array([0.1, 0.0]), now=0.1) is None
    True
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ..kinematics.model import Arm
from ..motion.jog import JogController
from .errors import PanelError


@dataclass
class Pace:
    """How fast the panel's motions go: shared by the controller and its motions, so that a
    change of speed applies to the motion under way.

    Attributes:
        velocity_limit: Each joint's speed limit (rad/s).
        dt: Control period (s).
        speed: Fraction (0..1] of the speed limits the motions use.
    """

    velocity_limit: np.ndarray
    dt: float
    speed: float

    @property
    def step(self) -> np.ndarray:
        """Largest change of each joint in one period (rad)."""
        return self.velocity_limit * self.speed * self.dt


@dataclass(eq=False, kw_only=True)
class Motion:
    """A motion of the panel (see the module docstring).

    Attributes:
        label: What the page calls it.
        created: When it was made (``time.perf_counter``, s).
        first_sent: When its first setpoint was written (``perf_counter`` s), or ``None``.
        paused: A paused motion gives no setpoint and does not end.
        fault: Why it ended early (the page shows it as a fault), or ``None``.
        events: What happened meanwhile, for the page's event list (the controller takes them).
    """

    kind: ClassVar[str] = "motion"

    label: str = ""
    created: float = field(default_factory=time.perf_counter)
    first_sent: float | None = None
    paused: bool = False
    fault: str | None = None
    events: list[str] = field(default_factory=list)

    def next_setpoint(self, q: np.ndarray, now: float) -> np.ndarray | None:
        """The setpoint (rad) that follows the commanded pose ``q`` at ``now`` (monotonic s), or
        ``None``: the motion has ended (unless it is paused)."""
        raise NotImplementedError

    def view(self) -> dict[str, Any]:
        """What the page shows of it."""
        return {"kind": self.kind, "label": self.label, "paused": self.paused}

    def heading(self) -> np.ndarray | None:
        """The joint angles it goes to (rad), where it has a single goal."""
        return None

    def repeat(self, frame: str, direction: np.ndarray, deadline: float) -> bool:
        """A held jog asked for again: keep going until ``deadline`` if it is this motion's
        (``True``); ``False`` for any other motion."""
        return False

    def release(self) -> bool:
        """The page let go of a held jog: whether this motion is one (it then ends)."""
        return False

    def pause(self) -> None:
        """Stop giving setpoints until :meth:`resume`.

        Raises:
            PanelError: This motion cannot pause.
        """
        raise PanelError("nothing to pause")

    def resume_point(self) -> np.ndarray:
        """The next setpoint of a paused motion (rad), to check the arm is still there.

        Raises:
            PanelError: Nothing is paused.
        """
        raise PanelError("nothing paused")


@dataclass(eq=False, kw_only=True)
class TargetMotion(Motion):
    """The joints go to ``target`` (rad), each at most ``pace.step`` per period."""

    kind: ClassVar[str] = "target"

    target: np.ndarray
    pace: Pace

    def next_setpoint(self, q: np.ndarray, now: float) -> np.ndarray | None:
        if np.all(np.abs(self.target - q) < 1e-9):
            return None
        step = self.pace.step
        return q + np.clip(self.target - q, -step, step)

    def heading(self) -> np.ndarray | None:
        return self.target


@dataclass(eq=False, kw_only=True)
class JogMotion(Motion):
    """The tool moves along ``direction`` of ``frame`` at ``jog_speed`` (m/s), one
    :meth:`~arm5_pin.motion.jog.JogController.step` per period: until ``deadline``
    (monotonic s; a held jog, extended by each repeat) or for ``remaining`` metres (a step jog).

    A period that cannot move the tool (a joint limit, a singularity, an obstacle) ends it with
    a :attr:`~Motion.fault`.
    """

    kind: ClassVar[str] = "jog"

    jogger: JogController
    arm: Arm
    direction: np.ndarray
    frame: str = "base"
    jog_speed: float = 0.0
    dt: float = 0.02
    deadline: float = math.inf
    remaining: float = math.inf

    def next_setpoint(self, q: np.ndarray, now: float) -> np.ndarray | None:
        if now > self.deadline or self.remaining <= 1e-6:
            return None
        jogger = self.jogger
        jogger.q = q.copy()  # from the pose actually commanded
        jogger.linear_speed = max(1e-6, min(self.jog_speed, self.remaining / self.dt))
        s = jogger.step()
        moved = float(np.linalg.norm(self.arm.fk(s.q)[:3, 3] - self.arm.fk(q)[:3, 3]))
        if not s.moving or moved < 1e-7:
            why = {"collision": "a collision", "obstacle": "an obstacle"}.get(s.reason, "a joint limit or singularity")
            self.fault = f"jog: the tool cannot move further that way ({why})"
            return None
        if math.isfinite(self.remaining):
            self.remaining -= moved
        return s.q

    def repeat(self, frame: str, direction: np.ndarray, deadline: float) -> bool:
        if frame != self.frame or not np.allclose(self.direction, direction, atol=1e-6):
            return False
        self.deadline = deadline
        return True

    def release(self) -> bool:
        return math.isfinite(self.deadline)


@dataclass(eq=False, kw_only=True)
class TrajectoryMotion(Motion):
    """Planned samples ``Q`` (rad, one per period from ``Q[0]``, the commanded pose), streamed
    from ``Q[1]`` on. A program's (``program``: its name) samples come in segments
    (``starts``: the first sample of each, ``labels``: their descriptions); with ``loop`` and
    ``loop_plan`` (the pass from its last waypoint, planned and checked when it started) it
    runs again and again."""

    kind: ClassVar[str] = "trajectory"

    Q: np.ndarray
    times: np.ndarray | None = None
    k: int = 0
    program: str | None = None
    segment: int = 0
    starts: list[int] = field(default_factory=list)
    labels: list[str] = field(default_factory=list)
    loop_plan: tuple[np.ndarray, list[int], list[str]] | None = None
    loop: bool = False
    loops_done: int = 0
    dt: float = 0.02

    def next_setpoint(self, q: np.ndarray, now: float) -> np.ndarray | None:
        if self.paused:
            return None
        self.k += 1
        if self.k >= len(self.Q) and self.loop and self.loop_plan is not None:
            self.Q, self.starts, self.labels = self.loop_plan
            self.times = np.arange(len(self.Q)) * self.dt
            self.k = 1 if len(self.Q) > 1 else 0
            self.loops_done += 1
            if self.program is not None:
                self.events.append(f"program {self.program}: pass {self.loops_done + 1}")
        if self.k >= len(self.Q):
            return None
        if self.starts:
            seg = max(i for i, s0 in enumerate(self.starts) if s0 <= self.k)
            if seg != self.segment:
                self.segment = seg
                if "placeholder" in self.labels[seg]:
                    self.events.append(f"program {self.program}: {self.labels[seg]}")
        return self.Q[self.k]

    def view(self) -> dict[str, Any]:
        out = super().view()
        out["progress"] = min(1.0, self.k / max(1, len(self.Q) - 1))
        if self.program is not None:
            out.update(
                program=self.program,
                segment=self.segment,
                segments=len(self.starts),
                step=self.labels[self.segment] if self.labels else "",
                loops=self.loops_done,
                loop=self.loop,
            )
        return out

    def pause(self) -> None:
        self.paused = True

    def resume_point(self) -> np.ndarray:
        if not self.paused:
            raise PanelError("nothing paused")
        return self.Q[min(self.k + 1, len(self.Q) - 1)]
