"""Teach and replay: programs of waypoints, planned as a whole before anything moves.

A program (TOML, written by ``arm5 teach``) holds named waypoints (joint angles and the tool
pose they give) and steps: a **joint move** to a waypoint (a synchronised S-curve,
:func:`arm5_pin.trajectory.plan_move`), a **line move** (the tool on a straight line through
the IK path, :func:`arm5_pin.motion.plan_cartesian`) or a **command** (a gripper or I/O step:
a placeholder that pauses and is logged; the firmware has no such output yet)::

    [program]
    name = "pick"
    speed = 0.5              # fraction of the joint speed and acceleration limits

    [[waypoints]]
    name = "above"
    q_deg = [90.0, 60.0, -30.0, 45.0, 90.0]
    tool_xyz_m = [0.0, 0.16, 0.06]      # what q_deg gives (checked when the program is planned)
    tool_rpy_deg = [...]

    [[steps]]
    move = "joint"           # or "line"
    to = "above"
    speed = 1.0              # optional: times the program's speed

    [[steps]]
    command = "gripper"      # placeholder
    value = "close"
    seconds = 0.5

A waypoint may give only ``tool_xyz_m``: it is solved by the IK (position mode) from the
pose before it. :func:`plan_program` plans every move before anything moves and refuses (a
:class:`ProgramError` naming the step) when a waypoint is unreachable, a waypoint's tool
pose no longer matches its joint angles (another description or calibration), a line cannot
be followed, a limit would be exceeded or, with a scene, a sample collides.
:func:`arm5_pin.hands_on.run.run_plan` streams the whole plan at 50 Hz.

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> arm = Arm.default()
    >>> a, b = np.radians([90, 60, -30, 45, 90]), np.radians([60, 70, -20, 30, 90])
    >>> prog = Program.from_waypoints(arm, [Waypoint("a", a), Waypoint("b", b, "line")], speed=0.5)
    >>> plan = plan_program(arm, prog, q0=np.radians([80, 70, -30, 40, 90]))
    >>> [s.kind for s in plan.segments], plan.duration > 0
    (['joint', 'line'], True)
"""

from __future__ import annotations

import logging
import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tomlkit

from .._deprecation import renamed, renamed_attribute
from .._query import CollisionQuery, as_query
from .._validate import array, nonnegative, real
from ..exceptions import InputError
from ..ik import solve_ik
from ..kinematics.model import Arm
from ..motion import plan_cartesian
from ..trajectory import hold, plan_move
from ..trajectory.spline import SampledTrajectory

log = logging.getLogger(__name__)


@dataclass
class Waypoint:
    """A pose recorded while jogging: joint angles (rad) and how the program should reach it."""

    name: str
    q: np.ndarray
    move: str = "joint"  # "joint", "line", or "io" (a placeholder step)


#: A waypoint's stored tool position may differ this much from its joint angles' FK (m).
POSE_TOLERANCE = 1e-3
#: Tool speed and acceleration of a line move at speed 1 (m/s, m/s^2).
LINE_SPEED = 0.1
LINE_ACCELERATION = 0.5


class ProgramError(InputError):
    """A program that cannot be read or run; ``field`` names the step or waypoint."""


#: The keys a program file may have, by table.
TOP_KEYS = ("program", "waypoints", "steps")
PROGRAM_KEYS = ("name", "speed")
WAYPOINT_KEYS = ("name", "q_deg", "tool_xyz_m", "tool_rpy_deg")
MOVE_KEYS = ("move", "to", "speed")
COMMAND_KEYS = ("command", "value", "seconds")
#: The placeholder commands a program may hold (logged and paused; no output on the board yet).
COMMANDS = ("gripper",)


def _known_keys(table: dict, prefix: str, allowed: tuple[str, ...]) -> None:
    for key in table:
        if key not in allowed:
            raise ProgramError(f"{prefix}{key}", f"unknown key (expected {', '.join(allowed)})")


def _tables(data: dict, key: str) -> list[dict]:
    items = data.get(key, [])
    if not isinstance(items, list) or not all(isinstance(t, dict) for t in items):
        raise ProgramError(key, f"expected an array of tables ([[{key}]]), got {items!r}")
    return items


def _fraction(value: object, field: str) -> float:
    x = real(value, field, error=ProgramError)
    if not 0 < x <= 1:
        raise ProgramError(field, f"must be in (0, 1], got {value!r}")
    return x


@dataclass
class Step:
    """One step of a program: a move to a waypoint, or a placeholder command."""

    move: str  # "joint", "line" or "command"
    to: str = ""
    speed: float = 1.0
    command: str = ""
    value: str = ""
    seconds: float = 0.5

    def describe(self) -> str:
        """A few words for a person."""
        if self.move == "command":
            return f"{self.command} {self.value}".strip()
        return f"{self.move} to {self.to}"


def _rpy(R: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad) of a rotation: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    return np.array([math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])


@dataclass
class Program:
    """Waypoints and steps (see the module docstring)."""

    name: str
    speed: float
    waypoints: dict[str, dict[str, list[float]]]
    steps: list[Step]
    source: str | None = None

    @classmethod
    def from_waypoints(cls, arm: Arm, waypoints: list[Waypoint], speed: float = 0.5, name: str = "program") -> Program:
        """A program that visits recorded waypoints in order (``io`` ones become commands)."""
        wps: dict[str, dict[str, list[float]]] = {}
        steps: list[Step] = []
        for w in waypoints:
            if w.move == "io":
                steps.append(Step("command", command="gripper", value="toggle"))
                continue
            T = arm.fk(w.q)
            wps[w.name] = {
                "q_deg": [round(float(x), 6) for x in np.degrees(w.q)],
                "tool_xyz_m": [round(float(x), 6) for x in T[:3, 3]],
                "tool_rpy_deg": [round(float(x), 4) for x in np.degrees(_rpy(T[:3, :3]))],
            }
            steps.append(Step(w.move, to=w.name))
        return cls(name, float(speed), wps, steps)

    # -- files ---------------------------------------------------------------------------
    @classmethod
    def load(cls, path: str | Path) -> Program:
        """Read a program file.

        Raises:
            ProgramError: Not TOML, or a field missing or of the wrong kind (named).
        """
        src = str(path)
        try:
            data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ProgramError(src, f"cannot read the program: {exc}") from exc
        _known_keys(data, "", TOP_KEYS)
        head = data.get("program", {})
        if not isinstance(head, dict):
            raise ProgramError("program", f"expected a table, got {head!r}")
        _known_keys(head, "program.", PROGRAM_KEYS)
        speed = _fraction(head.get("speed", 1.0), "program.speed")
        name = head.get("name", Path(path).stem)
        if not isinstance(name, str):
            raise ProgramError("program.name", f"expected a string, got {name!r}")
        wps: dict[str, dict[str, list[float]]] = {}
        for i, w in enumerate(_tables(data, "waypoints")):
            wname = w.get("name")
            if not isinstance(wname, str) or not wname:
                raise ProgramError(f"waypoints[{i}].name", f"expected a non-empty string, got {wname!r}")
            _known_keys(w, f"waypoints[{i}].", WAYPOINT_KEYS)
            if "q_deg" not in w and "tool_xyz_m" not in w:
                raise ProgramError(f"waypoints[{i}]", f"{wname}: needs q_deg or tool_xyz_m")
            wps[wname] = {
                k: array(v, f"waypoints[{i}].{k}", error=ProgramError).reshape(-1).tolist()
                for k, v in w.items()
                if k != "name"
            }
            for k in wps[wname]:
                if not isinstance(w[k], list):
                    raise ProgramError(f"waypoints[{i}].{k}", f"expected a list of numbers, got {w[k]!r}")
        steps = []
        for i, st in enumerate(_tables(data, "steps")):
            if "command" in st:
                _known_keys(st, f"steps[{i}].", COMMAND_KEYS)
                command, value = st["command"], st.get("value", "")
                if command not in COMMANDS:
                    raise ProgramError(f"steps[{i}].command", f"expected one of {', '.join(COMMANDS)}, got {command!r}")
                if not isinstance(value, str):
                    raise ProgramError(f"steps[{i}].value", f"expected a string, got {value!r}")
                seconds = nonnegative(st.get("seconds", 0.5), f"steps[{i}].seconds", error=ProgramError, unit="s")
                steps.append(Step("command", command=command, value=value, seconds=seconds))
                continue
            _known_keys(st, f"steps[{i}].", MOVE_KEYS)
            move, to = st.get("move"), st.get("to")
            if move not in ("joint", "line"):
                raise ProgramError(f"steps[{i}].move", f"expected 'joint' or 'line', got {move!r}")
            if not isinstance(to, str) or to not in wps:
                raise ProgramError(f"steps[{i}].to", f"no waypoint named {to!r}")
            sp = _fraction(st.get("speed", 1.0), f"steps[{i}].speed")
            steps.append(Step(move, to=to, speed=sp))
        if not steps:
            raise ProgramError("steps", "the program has no steps")
        return cls(name, speed, wps, steps, src)

    def to_toml(self) -> str:
        """The program as TOML text (comments say the units)."""
        doc = tomlkit.document()
        doc.add(tomlkit.comment("arm5 program (arm5 teach); run it with: arm5 run FILE --port PORT"))
        doc.add(tomlkit.comment("q_deg: joint angles (deg); tool_xyz_m: the tool position they give (m)"))
        head = tomlkit.table()
        head.add("name", self.name)
        head.add("speed", self.speed)
        head["speed"].comment("fraction of the joint speed and acceleration limits")
        doc.add("program", head)
        wps = tomlkit.aot()
        for name, w in self.waypoints.items():
            t = tomlkit.table()
            t.add("name", name)
            for k, v in w.items():
                t.add(k, v)
            wps.append(t)
        doc.add("waypoints", wps)
        steps = tomlkit.aot()
        for s in self.steps:
            t = tomlkit.table()
            if s.move == "command":
                t.add("command", s.command)
                t.add("value", s.value)
                t.add("seconds", s.seconds)
                t["command"].comment("placeholder: no gripper/I/O output on the board yet")
            else:
                t.add("move", s.move)
                t.add("to", s.to)
                if s.speed != 1.0:
                    t.add("speed", s.speed)
            steps.append(t)
        doc.add("steps", steps)
        return tomlkit.dumps(doc)

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_toml` to ``path``."""
        p = Path(path)
        p.write_text(self.to_toml(), encoding="utf-8")
        return p


@dataclass
class Segment:
    """One planned step: its kind, the step's description and the trajectory (rad)."""

    kind: str
    label: str
    trajectory: object
    command: str = ""


@dataclass(kw_only=True)
class Plan:
    """A program planned from ``q0`` (rad): segments in order (``q_start`` is the old name of ``q0``)."""

    q0: np.ndarray
    segments: list[Segment] = field(default_factory=list)

    q_start = renamed_attribute("q0")

    @property
    def duration(self) -> float:
        """Total duration (s)."""
        return float(sum(s.trajectory.duration for s in self.segments))  # type: ignore[attr-defined]

    def summary(self) -> str:
        """The segments in a line."""
        return "; ".join(f"{s.label} {s.trajectory.duration:.2f} s" for s in self.segments)  # type: ignore[attr-defined]

    def trajectory(self) -> object:
        """The whole plan as one trajectory through its 50 Hz setpoints (for a preview)."""
        t, q, _ = self.samples(50.0)
        return SampledTrajectory(t, q)

    def samples(self, rate_hz: float = 50.0) -> tuple[np.ndarray, np.ndarray, list[tuple[int, Segment]]]:
        """``(times, q, events)``: setpoints at ``rate_hz`` across every segment, and the sample
        index at which each command segment starts."""
        ts, qs, events = [], [], []
        t0, n = 0.0, 0
        for seg in self.segments:
            t, q = seg.trajectory.resample(rate_hz)  # type: ignore[attr-defined]
            if ts:
                t, q = t[1:], q[1:]  # the junction is the previous segment's last sample
            if seg.kind == "command":
                events.append((n, seg))
            ts.append(t + t0)
            qs.append(q)
            n += len(t)
            t0 += seg.trajectory.duration  # type: ignore[attr-defined]
        return np.concatenate(ts), np.concatenate(qs), events


def _waypoint_q(arm: Arm, name: str, w: dict[str, list[float]], q_prev: np.ndarray) -> np.ndarray:
    if "q_deg" in w:
        q = np.radians(np.array(w["q_deg"], dtype=float))
        if q.shape != (arm.nq,):
            raise ProgramError(f"waypoint {name}", f"q_deg has {q.size} values, the arm {arm.nq} joints")
        if not arm.within_limits(q, tol=1e-9):
            raise ProgramError(
                f"waypoint {name}", f"{np.round(np.degrees(q), 3).tolist()} deg is outside the joint limits"
            )
        if "tool_xyz_m" in w:
            err = float(np.linalg.norm(arm.fk(q)[:3, 3] - np.array(w["tool_xyz_m"])))
            if err > POSE_TOLERANCE:
                raise ProgramError(
                    f"waypoint {name}",
                    f"its joint angles put the tool {err * 1e3:.1f} mm from the taught tool_xyz_m: the "
                    "description or calibration changed since it was taught",
                )
        return q
    r = solve_ik(arm, np.array(w["tool_xyz_m"], dtype=float), mode="position", q0=q_prev)
    if not r.success:
        raise ProgramError(f"waypoint {name}", f"tool_xyz_m {w['tool_xyz_m']} is unreachable: {r.message}")
    return r.q


@renamed(q_start="q0")
def plan_program(
    arm: Arm,
    program: Program,
    q0: np.ndarray | None = None,
    *,
    speed: float | None = None,
    loops: int = 1,
    is_free: Callable[[np.ndarray], bool] | None = None,
    check_rate_hz: float = 50.0,
    checker: CollisionQuery | None = None,
) -> Plan:
    """Plan every step of ``program`` (``loops`` times) from ``q0`` (rad; default: the first
    waypoint), before anything moves.

    Args:
        q0: The start pose (rad; ``q_start`` is its deprecated name).
        speed: Speed scaling in (0, 1] (default: the program's).
        is_free: Scene hook ``is_free(q) -> bool``; every sample is checked at ``check_rate_hz``.
        checker: A :class:`arm5_pin.collision.CollisionQuery` (arm and scene): every move is
            checked continuously with its ``check_motion`` (between the
            samples too), and a move that touches anything is refused naming the pair.

    Raises:
        ProgramError: The step that cannot be run and why.
    """
    s0 = program.speed if speed is None else float(speed)
    if not (math.isfinite(s0) and 0.0 < s0 <= 1.0):
        raise ProgramError("speed", f"must be in (0, 1], got {speed!r}")
    if not isinstance(loops, int) or loops < 1:
        raise ProgramError("loop", f"must be a positive integer, got {loops!r}")
    targets: dict[str, np.ndarray] = {}
    q = None if q0 is None else arm.check_q(q0, field="q0")
    for step in program.steps:  # resolve the waypoints in order (IK seeds from the previous)
        if step.move != "command" and step.to not in targets:
            seed = q if q is not None else arm.neutral()
            targets[step.to] = _waypoint_q(arm, step.to, program.waypoints[step.to], seed)
            q = targets[step.to]
    first = next((targets[s.to] for s in program.steps if s.move != "command"), None)
    if first is None:
        raise ProgramError("steps", "the program has no move")
    q = first.copy() if q0 is None else arm.check_q(q0, field="q0")
    if not arm.within_limits(q, tol=1e-9):
        raise ProgramError("q0", "the start pose is outside the joint limits")
    plan = Plan(q0=q.copy())
    for loop in range(loops):
        for i, step in enumerate(program.steps):
            label = f"{'' if loops == 1 else f'loop {loop + 1} '}step {i + 1} ({step.describe()})"
            s = s0 * step.speed
            if step.move == "command":
                plan.segments.append(Segment("command", label, hold(q, step.seconds), f"{step.command} {step.value}"))
                continue
            target = targets[step.to]
            if np.max(np.abs(target - q)) < 1e-9:
                continue
            try:
                if step.move == "joint":
                    traj = plan_move(
                        q,
                        target,
                        "scurve",
                        arm=arm,
                        velocity_limit=arm.velocity_limit * s,
                        acceleration_limit=arm.acceleration_limit * s,
                    )
                else:
                    traj = _line(arm, q, target, s, label, check_rate_hz)
            except ProgramError:
                raise
            except InputError as exc:  # the move cannot be timed at this speed (e.g. a tiny one)
                raise ProgramError(
                    label, f"cannot be planned at speed {s:g} (program speed x step speed): {exc}"
                ) from exc
            _, qs = traj.resample(check_rate_hz)
            bad = ~arm.within_limits(qs, tol=1e-6)
            if np.any(bad):
                raise ProgramError(label, f"a joint limit is exceeded at sample {int(np.argmax(bad))}")
            if is_free is not None:
                for k, qk in enumerate(qs):
                    if not is_free(qk):
                        raise ProgramError(label, f"collision at t = {k / check_rate_hz:.2f} s of the move")
            if checker is not None:
                _check_segment(checker, label, traj)
            plan.segments.append(Segment(step.move, label, traj))
            q = target
    if not plan.segments:
        raise ProgramError("steps", "nothing to do: every waypoint is where the arm already is")
    return plan


#: How far the tool may leave a taught line so that the line ends in the waypoint's own joint
#: angles when the IK along it arrives in another configuration of the same tool pose (m).
LINE_TOLERANCE = 1e-3
#: How often a line that is too fast for a joint (near a singularity) is planned again at half
#: the tool speed.
LINE_SLOWDOWNS = 6


def _line(arm: Arm, q: np.ndarray, target: np.ndarray, s: float, label: str, rate_hz: float) -> SampledTrajectory:
    """The straight tool line from ``q`` to the waypoint ``target`` (rad), timed at speed scale ``s``.

    Near a singularity a joint may need more than its speed limit for the line: the line is
    planned again at half the tool speed, up to :data:`LINE_SLOWDOWNS` times. When the IK along
    the line arrives at the waypoint's tool pose in another configuration (the elbow on the other
    side of stretched, say), the line is bent towards the waypoint's own joint angles in
    proportion to the progress along it, if the tool then stays within :data:`LINE_TOLERANCE`
    of the line.

    Raises:
        ProgramError: The line cannot be made; the message says why and what to do.
    """
    speed, accel = LINE_SPEED * s, LINE_ACCELERATION * s
    for _ in range(LINE_SLOWDOWNS + 1):
        m = plan_cartesian(
            arm,
            arm.fk(q),
            arm.fk(target),
            mode="pose",
            orientation="arm",
            q0=q,
            profile="scurve",
            linear_speed_limit=speed,
            linear_acceleration_limit=accel,
        )
        if m.success or not m.path.success or not m.violations:
            break
        speed, accel = speed / 2, accel / 2  # too fast for a joint: slower along the same line
    hint = 'record this waypoint as a joint move (key p when teaching; move = "joint" in the file) or teach one between'
    if not m.path.success:
        raise ProgramError(label, f"the tool cannot follow the straight line: {m.path.summary()}; {hint}")
    if not m.success:
        near = [w for w, qq in (("starts", q), ("ends", target)) if _singular(arm, qq)]
        why = (
            f"the line {' and '.join(near)} next to a singularity (the arm's Jacobian nearly loses rank, e.g. "
            "the elbow stretched), where a straight tool line needs joint accelerations no slower line avoids; "
            if near
            else ""
        )
        raise ProgramError(
            label,
            f"{why}the straight line needs more than the joints allow even at {speed / (LINE_SPEED * s):.2g} of "
            f"the line speed: {m.summary()}; {hint}",
        )
    times, qs = m.trajectory.resample(rate_hz)
    off = target - qs[-1]
    if np.max(np.abs(off)) > 1e-3:
        progress = np.linspace(0.0, 1.0, len(times)) if len(times) > 1 else np.ones(1)
        bent = qs + progress[:, None] * off
        on_line = arm.fk(qs)[:, :3, 3]
        error = float(np.max(np.linalg.norm(arm.fk(bent)[:, :3, 3] - on_line, axis=1)))
        if error > LINE_TOLERANCE:
            j = int(np.argmax(np.abs(off)))
            names = arm.joint_names
            raise ProgramError(
                label,
                f"the line ends in another arm configuration than the waypoint: {names[j]} arrives at "
                f"{math.degrees(qs[-1][j]):.2f} deg, taught {math.degrees(target[j]):.2f} deg (the same tool pose "
                "reached the other way, e.g. the elbow on the other side of stretched, a singularity); ending in "
                f"the taught angles would take the tool {error * 1e3:.1f} mm off the line; {hint}",
            )
        log.info("%s: the line ends in the waypoint's own configuration (tool within %.2f mm)", label, error * 1e3)
        qs = bent
    qs[-1] = target  # end exactly on the waypoint
    return SampledTrajectory(times, qs)


#: Smallest singular value of the tool Jacobian (its ``min(6, n)`` singular values, m/rad and
#: rad/rad) below which a pose counts as next to a singularity in the messages.
SINGULAR_SIGMA = 2e-3


def _singular(arm: Arm, q: np.ndarray) -> bool:
    """Whether ``q`` is next to a singularity of the tool (the Jacobian's smallest singular
    value below :data:`SINGULAR_SIGMA`)."""
    sigma = np.linalg.svd(arm.jacobian(q), compute_uv=False)
    return bool(sigma[min(6, arm.nq) - 1] < SINGULAR_SIGMA)


def _check_segment(checker: CollisionQuery, label: str, traj: object) -> None:
    report = as_query(checker, "checker", ProgramError).check_motion(traj)
    if not report.success:
        c = report.contact
        what = f"{c.a} touches {c.b}" if c is not None else "a collision"
        raise ProgramError(label, f"the move collides: {what} at t = {report.time:.2f} s of the move")
