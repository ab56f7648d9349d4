"""The panel's programs: names, taught waypoints, and a program planned into the control
rate's setpoints (every sample checked) before anything moves.

Programs are :class:`~arm5_pin.planning.program.Program` objects (the format ``arm5 teach``
writes); the panel keeps them by name. :class:`ProgramCommands` is the part of
:class:`~arm5_pin.panel.controller.PanelController` that teaches, adds, loads, saves, runs,
pauses and resumes them.

Example:
    >>> program_name("pick-1")
    'pick-1'
    >>> program_name("../etc")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    arm5_pin.panel.errors.PanelInputError: program: a program name is 1..40 letters, ... got '../etc'
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..kinematics.model import Arm
from ..planning.program import Program, ProgramError, Waypoint, plan_program
from .errors import PanelError, PanelInputError
from .motions import TrajectoryMotion

__all__ = [
    "PROGRAM_NAME",
    "TEACH_MOVES",
    "ProgramCommands",
    "check_move",
    "plan_setpoints",
    "program_name",
    "teach",
    "through_waypoints",
]

#: The one rule for program names (the page's Record waypoint, Save, Run and the program folder):
#: 1..40 letters, digits, '-' and '_', so that a name is also the program's file name.
PROGRAM_NAME = re.compile(r"[A-Za-z0-9_-]{1,40}")
#: What a taught waypoint is reached by (the moves of :mod:`arm5_pin.planning.program`).
TEACH_MOVES = ("joint", "line")


def program_name(name: object, field_name: str = "program") -> str:
    """``name`` checked by :data:`PROGRAM_NAME` (one rule for teach, save, run and load).

    Raises:
        PanelInputError: Not such a name (``field_name`` is named).
    """
    if not isinstance(name, str) or not PROGRAM_NAME.fullmatch(name):
        raise PanelInputError(
            field_name, f"a program name is 1..40 letters, digits, '-' and '_' (a file name), got {name!r}"
        )
    return name


def check_move(move: object) -> str:
    """``move`` checked: one of :data:`TEACH_MOVES`."""
    if move not in TEACH_MOVES:
        raise PanelInputError("move", f"expected one of {', '.join(TEACH_MOVES)}, got {move!r}")
    return str(move)


def teach(arm: Arm, prog: Program, q: np.ndarray, move: str) -> str:
    """Append ``q`` (rad) to ``prog`` as a new waypoint ``wp<k>`` reached by a ``joint`` or
    ``line`` move (its tool pose from ``arm``). Returns the waypoint's name."""
    k = len(prog.waypoints) + 1
    while f"wp{k}" in prog.waypoints:
        k += 1
    taught = Program.from_waypoints(arm, [Waypoint(f"wp{k}", q, move)])
    prog.waypoints.update(taught.waypoints)
    prog.steps += taught.steps
    return f"wp{k}"


def through_waypoints(
    arm: Arm, name: str, waypoints: Sequence[np.ndarray], moves: Sequence[str] | None, speed: float
) -> Program:
    """A program through joint-space waypoints (rad, checked by the caller) reached by joint
    moves (or ``moves[k]``: ``joint`` / ``line``).

    Raises:
        PanelInputError: No waypoint, or ``moves`` of another length or an unknown move.
    """
    if not waypoints:
        raise PanelInputError("waypoints", "a program needs at least one waypoint")
    moves = list(moves) if moves is not None else ["joint"] * len(waypoints)
    if len(moves) != len(waypoints) or any(m not in TEACH_MOVES for m in moves):
        raise PanelInputError("moves", f"expected {len(waypoints)} of {', '.join(TEACH_MOVES)}, got {moves!r}")
    taught = [Waypoint(f"wp{k + 1}", q, m) for k, (q, m) in enumerate(zip(waypoints, moves, strict=True))]
    return Program.from_waypoints(arm, taught, speed=speed, name=name)


def plan_setpoints(
    arm: Arm,
    prog: Program,
    q_start: np.ndarray,
    rate_hz: float,
    is_free: Callable[[np.ndarray], bool] | None = None,
) -> tuple[np.ndarray, list[int], list[str]]:
    """A program planned from ``q_start`` (rad; every sample checked with ``is_free``): its
    setpoints at ``rate_hz`` (Hz), the first sample of each segment and the segments' labels
    (a command segment's with its placeholder command).

    Raises:
        PanelError: The program cannot be planned (:class:`~arm5_pin.planning.program.ProgramError`
            names the step).
    """
    try:
        plan = plan_program(arm, prog, q_start, is_free=is_free, check_rate_hz=rate_hz)
    except ProgramError as exc:
        raise PanelError(f"program {prog.name}: {exc}") from exc
    _, Q, _ = plan.samples(rate_hz)
    starts, labels, n = [], [], 0
    for k, seg in enumerate(plan.segments):
        _, qs = seg.trajectory.resample(rate_hz)  # type: ignore[attr-defined]
        starts.append(n)
        labels.append(seg.label if not seg.command else f"{seg.label}: {seg.command} (placeholder)")
        n += len(qs) - (1 if k else 0)
    return Q, starts, labels


class ProgramCommands:
    """The program commands of :class:`~arm5_pin.panel.controller.PanelController`: teach, add,
    load, save, run, pause and resume."""

    def teach(self, program: object, move: str = "joint") -> int:
        """Append the commanded pose to ``program`` (created if new) as a waypoint reached by a
        ``joint`` move (an S-curve) or a ``line`` move (the tool on a straight line). Returns the
        program's step count."""
        name = self._program_name(program)
        move = check_move(move)
        with self._lock:
            q = self.q_cmd.copy()
            prog = self.programs.get(name)
            if prog is None:
                prog = Program(name, self.speed, {}, [])
                self.programs[name] = prog
            with self._plan_lock:
                wp = teach(self.arm, prog, q, move)
            count = len(prog.steps)
        self._event(f"{name}: waypoint {wp} recorded ({move} move)")
        return count

    def add_program(self, name: object, waypoints: Sequence[object], moves: Sequence[str] | None = None) -> Program:
        """Add (or replace) a program through joint-space waypoints (rad, each checked), reached
        by joint moves (or ``moves[k]``: ``joint`` / ``line``)."""
        n = self._program_name(name)
        wps = [self.check_q(w, f"{n}.waypoints[{k}]") for k, w in enumerate(waypoints)]
        with self._plan_lock:
            prog = through_waypoints(self.arm, n, wps, moves, self.speed)
        with self._lock:
            self.programs[n] = prog
        return prog

    def load_program(self, path: str | Path) -> Program:
        """Read a program file (:meth:`arm5_pin.planning.program.Program.load`) and keep it by its name.

        Raises:
            ProgramError: The file cannot be read (the field is named).
        """
        prog = Program.load(path)
        try:
            prog.name = self._program_name(prog.name, "name")
        except PanelInputError as exc:
            raise PanelInputError("name", f"{path}: {exc}") from exc
        with self._lock:
            self.programs[prog.name] = prog
        self._event(f"program {prog.name} loaded from {path}")
        return prog

    def save_program(self, name: object, path: str | Path) -> Path:
        """Write a program to ``path`` (TOML, :meth:`arm5_pin.planning.program.Program.save`)."""
        n = self._program_name(name, "name")
        with self._lock:
            prog = self.programs.get(n)
        if prog is None:
            raise PanelError(f"program: no program {n!r}")
        out = prog.save(path)
        self._event(f"program {n} saved to {out}")
        return out

    @staticmethod
    def _program_name(name: object, field_name: str = "program") -> str:
        """``name`` checked by :data:`~arm5_pin.panel.programs.PROGRAM_NAME` (one rule for teach,
        save, run and load)."""
        return program_name(name, field_name)

    def _plan_program(self, prog: Program, q_start: np.ndarray) -> tuple[np.ndarray, list[int], list[str]]:
        """A program planned from ``q_start`` (every sample checked): its setpoints at the
        control rate, the first sample of each segment and the segments' labels."""
        with self._plan_lock:
            Q, starts, labels = plan_setpoints(self.arm, prog, q_start, self.rate_hz, self.is_free)
        Q = self.limits.check(Q, field="program")
        return Q, starts, labels

    def run_program(self, name: object, loop: bool = False) -> None:
        """Run a program from the commanded pose through its steps (``loop``: again and again).

        The whole program (and, with ``loop``, the pass from its last waypoint back to its
        first) is planned and checked before anything moves.
        """
        n = self._program_name(name, "name")
        if not isinstance(loop, bool | np.bool_):
            raise PanelInputError("loop", f"expected true or false, got {loop!r}")
        loop = bool(loop)
        self._require_enabled()
        with self._lock:
            prog = self.programs.get(n)
            if prog is None or not prog.steps:
                raise PanelError(f"program: no program {n!r} with steps")
            q0 = self.q_cmd.copy()
        Q, starts, labels = self._plan_program(prog, q0)
        again = self._plan_program(prog, Q[-1]) if loop else None
        with self._lock:
            self._start(
                TrajectoryMotion(
                    label=f"program {n}",
                    times=np.arange(len(Q)) * self.dt,
                    Q=Q,
                    program=n,
                    starts=starts,
                    labels=labels,
                    loop_plan=again,
                    loop=loop,
                    dt=self.dt,
                )
            )
            self.preview = None
            self.collision = None
        self._wake.set()
        self._event(f"program {n} started ({len(prog.steps)} steps{', loop' if loop else ''})")

    def pause(self) -> None:
        """Pause a running program or move (stops where it is; :meth:`resume` goes on)."""
        with self._lock:
            m = self._motion
            if m is None:
                raise PanelError("nothing to pause")
            m.pause()
            if self._streaming:
                self._stop_pending = True

    def resume(self) -> None:
        """Resume a paused program or move from the sample where it stopped (a program's line
        moves stay on their lines)."""
        self._require_enabled()
        with self._lock:
            m = self._motion
            if m is None:
                raise PanelError("nothing paused")
            q_next = m.resume_point()
            if np.max(np.abs(q_next - self.q_cmd)) > 2 * float(np.max(self._loop_arm.velocity_limit)) * self.dt:
                raise PanelError("the arm moved since the pause: run the program again")
            m.paused = False
            self.stop = None
        self._wake.set()
