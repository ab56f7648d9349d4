"""``arm5 ports``, ``arm5 jog``, ``arm5 teach``, ``arm5 run``, ``arm5 calibrate``,
``arm5 calibrate-kinematics``: hands on the arm."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..hardware.drivers import open_driver
from ..hardware.ports import list_ports, resolve_port
from ._common import add_params_argument, load_arm, load_params, print_json
from .hardware import add_yes_argument, board_summary, confirm_first_move


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("ports", help="list serial ports with USB ids and a guess of the board")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--no-sim", action="store_true", help="leave out the emulated board")
    p.set_defaults(func=cmd_ports)

    p = sub.add_parser("jog", help="move the arm from the keyboard (or a key script)")
    _jog_arguments(p)
    p.set_defaults(func=cmd_jog)

    p = sub.add_parser("teach", help="jog and record waypoints, then save them as a program (TOML)")
    _jog_arguments(p)
    p.add_argument("-o", "--output", required=True, metavar="PROGRAM.toml", help="program file to write")
    p.add_argument("--names", default="", metavar="A,B,...", help="names of the recorded waypoints, in order")
    p.add_argument("--program-speed", type=float, default=0.5, metavar="S", help="speed scaling of the program (0..1]")
    p.set_defaults(func=cmd_teach)

    p = sub.add_parser("run", help="plan a taught program and stream it")
    p.add_argument("program", metavar="PROGRAM.toml")
    _port_argument(p)
    p.add_argument("--loop", type=int, default=1, metavar="N", help="run the program N times (default 1)")
    p.add_argument("--speed", type=float, default=None, metavar="S", help="speed scaling (0..1], over the file's")
    p.add_argument("--preview", metavar="FILE.html", help="write the planned motion as an HTML animation first")
    p.add_argument("--plan-only", action="store_true", help="plan and check, stream nothing")
    p.add_argument("--start", nargs="+", type=float, metavar="Q", help="the pose the arm is in (deg)")
    p.add_argument("--twin", action="store_true", help="show the live twin in a meshcat viewer")
    _scene_argument(p)
    add_yes_argument(p)
    add_params_argument(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("calibrate", help="calibrate the servos: pulses at reference angles, fit, write back")
    _port_argument(p)
    p.add_argument("--joint", action="append", metavar="J", help="joint name or number (repeatable; default all)")
    p.add_argument("--keys", metavar="FILE", help="commands from a file (default: stdin)")
    p.add_argument("--write", metavar="FILE.toml", help="description file to update (default: --params)")
    p.add_argument("--header", metavar="FILE.h", help="firmware header to regenerate (default: next to the file)")
    add_params_argument(p)
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("calibrate-kinematics", help="identify joint offsets and link lengths from measurements")
    p.add_argument("data", metavar="DATA.csv", help="CSV: joint1..jointN (deg), x, y, z (m) of the tool")
    p.add_argument("--identify", default="theta_offset,a,d", help="parameter kinds (theta_offset,a,d)")
    p.add_argument("-o", "--output", metavar="FILE.toml", help="write the corrected description")
    p.add_argument("--json", action="store_true", help="print JSON")
    add_params_argument(p)
    p.set_defaults(func=cmd_calibrate_kinematics)


def _port_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", required=True, help="serial port, 'auto' (the one arm board) or 'sim'")


def _scene_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scene", metavar="FILE.toml", help="obstacles (a collision scene file): avoid them")


def _checker(args: argparse.Namespace, arm):
    """The :class:`~arm5_pin.collision.CollisionChecker` of ``--scene`` (None without one)."""
    if not getattr(args, "scene", None):
        return None
    from ..collision import CollisionChecker, Scene

    scene = Scene.from_file(args.scene)
    print(f"scene {args.scene}: {', '.join(o.name for o in scene) or 'no objects'}", file=sys.stderr)
    return CollisionChecker(arm, scene)


def _jog_arguments(p: argparse.ArgumentParser) -> None:
    _port_argument(p)
    p.add_argument(
        "--keys", metavar="FILE", help="scripted keys: lines 'SECONDS KEY down|up' (default: stdin if not a tty)"
    )
    p.add_argument("--keymap", metavar="FILE.toml", help="remap keys: a [keys] table of key = action")
    p.add_argument(
        "--gamepad",
        nargs="?",
        type=int,
        const=0,
        default=None,
        metavar="N",
        help="jog from gamepad N (default 0) instead of the keys; needs the extra 'gamepad' (pygame)",
    )
    p.add_argument(
        "--gamepad-map", metavar="FILE.toml", help="remap the gamepad: dead_zone, joint_axis, [axes], [buttons]"
    )
    p.add_argument(
        "--start", nargs="+", type=float, metavar="Q", help="the pose the arm is in (deg); default: mid-range"
    )
    p.add_argument("--mode", choices=("cartesian", "joint"), default="cartesian")
    p.add_argument("--frame", choices=("base", "tool"), default="base")
    p.add_argument("--task", choices=("position", "position+axis"), default="position")
    p.add_argument(
        "--tool-speed", dest="linear_speed", type=float, default=0.03, metavar="M_S", help="tool speed (m/s)"
    )
    p.add_argument(
        "--tool-turn-speed",
        dest="angular_speed",
        type=float,
        default=30.0,
        metavar="DEG_S",
        help="tool turning speed of the rotation keys (deg/s)",
    )
    p.add_argument("--joint-speed", type=float, default=30.0, metavar="DEG_S", help="joint speed (deg/s)")
    p.add_argument("--rate", type=float, default=50.0, metavar="HZ", help="setpoint rate (Hz, >= 50)")
    p.add_argument("--twin", action="store_true", help="show the live twin in a meshcat viewer")
    _scene_argument(p)
    p.add_argument("--json", action="store_true", help="print a JSON report")
    add_yes_argument(p)
    add_params_argument(p)


def cmd_ports(args: argparse.Namespace) -> int:
    ports = list_ports(include_sim=not args.no_sim)
    if args.json:
        print_json([p.to_dict() for p in ports])
        return 0
    width = max(len(p.device) for p in ports) if ports else 6
    print(f"{'port':<{width}}  {'usb id':<9}  {'board':<5}  guess")
    for p in ports:
        print(
            f"{p.device:<{width}}  {p.usb_id():<9}  {'yes' if p.arm_board else 'no':<5}  {p.guess or '-'}"
            + (f" - {p.description}" if p.description else "")
        )
    # the same count as the JSON: entries with arm_board, but `sim` (a board started on demand)
    boards = [p for p in ports if p.arm_board and p.device != "sim"]
    emulated = sum(p.emulated for p in boards)
    line = f"{len(boards)} arm board(s): {len(boards) - emulated} plugged in, {emulated} emulated (arm5 sim)"
    if len(boards) == 1:
        line += f"; --port auto picks {boards[0].device}"
    print(line + ("; --port sim starts an emulated board" if not args.no_sim else ""), file=sys.stderr)
    return 0


def _key_source(args: argparse.Namespace):
    from ..hands_on.keys import ScriptedKeys, TerminalKeys, parse_key_script

    if args.keys:
        return ScriptedKeys(parse_key_script(Path(args.keys).read_text(encoding="utf-8"), args.keys))
    if not sys.stdin.isatty():
        return ScriptedKeys(parse_key_script(sys.stdin.read(), "stdin"))
    return TerminalKeys()


def _start(args: argparse.Namespace, arm) -> np.ndarray:
    if args.start is None:
        return arm.neutral()
    if len(args.start) != arm.nq:
        raise ValueError(f"--start: expected {arm.nq} joint angles (deg), got {len(args.start)}")
    return np.radians(args.start)


def _twin(args: argparse.Namespace, driver, arm):
    if not getattr(args, "twin", False):
        return None, None
    from ..hands_on.twin import LiveTwin
    from ..viz import ArmViewer

    viewer = ArmViewer(arm)
    twin = LiveTwin(driver, viewer, arm=arm)  # with servo models: the torque margins too
    # real hardware: its state (what it outputs, or measures); the emulated board: its servo
    # model, read from its log without serial traffic
    emulated = twin.trace is not None
    twin.use_status = not emulated
    what = "the emulated servos" if emulated else "the board's STATUS pulses"
    if not emulated and driver.capabilities.position_feedback:
        what = "the servos' measured positions"
    print(f"live twin: {viewer.url} (solid: {what}; ghost: commanded)", file=sys.stderr)
    return twin, viewer


class JogDisplay:
    """What ``arm5 jog`` and ``arm5 teach`` show while they run, on ``stream`` (stderr).

    The status: mode, frame, speed (and the selected joint in joint mode), the pose (deg), the
    tool point (mm) and whether the arm moves (and why it is slowed). On a terminal it is one
    line redrawn in place (carriage return, erase line); otherwise a plain line whenever the
    mode, frame, speed or motion changes, and every 0.5 s (session clock) while moving. Events
    ("waypoint recorded: above (joint move)") get a line of their own either way.
    """

    def __init__(self, arm, controller, stream=None, tty: bool | None = None) -> None:
        self.arm = arm
        self.c = controller
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self._last_key: str | None = None
        self._last_t = -1e9
        self._line = ""
        self.lines = 0  # plain lines or redraws written

    def status(self, step) -> tuple[str, str]:
        """``(what, pose)``: the mode/frame/speed/motion part and the pose part of the line."""
        c = self.c
        if c.mode == "joint":
            speed = f"{np.degrees(c.joint_speed):g} deg/s, {self.arm.joint_names[c.selected]} selected"
        else:
            speed = f"tool {c.linear_speed * 1e3:g} mm/s, turn {np.degrees(c.angular_speed):g} deg/s"
        state = "moving" if step.moving else "stopped"
        if step.moving and step.scale < 1.0:
            state += f" at {step.scale:.0%}" + (f" ({step.reason})" if step.reason else "")
        q = " ".join(f"{v:.1f}" for v in np.degrees(step.q))
        xyz = " ".join(f"{v * 1e3:.1f}" for v in self.arm.fk(step.q)[:3, 3])
        return f"{c.mode} mode, {c.frame} frame, {speed} | {state}", f"q {q} deg | tool {xyz} mm"

    def step(self, t: float, step) -> None:
        """After each period (``JogSession.on_step``)."""
        what, pose = self.status(step)
        if self.tty:
            self._line = f"{what} | {pose}"
            self._write("\r\x1b[2K" + self._line)
        elif what != self._last_key or (step.moving and t - self._last_t >= 0.5):
            self._write(f"{what} | {pose}\n")
            self._last_t = t
        self._last_key = what

    def event(self, t: float, text: str) -> None:
        """A line of its own (``JogSession.on_event``); on a terminal the status comes back below."""
        if self.tty:
            self._write(f"\r\x1b[2K{text}\n{self._line}")
        else:
            self._write(f"{text}\n")

    def close(self) -> None:
        """End the redrawn line."""
        if self.tty and self._line:
            self._write("\n")

    def _write(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()
        self.lines += 1


def _jog(args: argparse.Namespace, names: list[str] = ()):
    from ..hands_on.session import JogSession, start_pose
    from ..motion.jog import CheckerScene, JogController, load_keymap

    params = load_params(args)
    arm = load_arm(args)
    checker = _checker(args, arm)  # read the scene before the port opens
    keymap = load_keymap(args.keymap)
    pad = None
    if getattr(args, "gamepad", None) is not None:  # find the gamepad before the port opens
        from ..hands_on.gamepad import load_gamepad_map, open_gamepad

        pad = (load_gamepad_map(args.gamepad_map), open_gamepad(args.gamepad))
        keys = None
    else:
        keys = _key_source(args)  # read the script before the port opens
    q_start = _start(args, arm)
    port = resolve_port(args.port)
    driver = open_driver(params, port)  # the bus driver for a bus arm, else the Mega2560 bridge
    twin = viewer = None
    try:
        confirm_first_move(args, port, driver)
        twin, viewer = _twin(args, driver, arm)
        q0 = start_pose(driver, q_start)
        c = JogController(
            arm,
            q0,
            rate_hz=args.rate,
            linear_speed=args.linear_speed,
            angular_speed=np.radians(args.angular_speed),
            joint_speed=np.radians(args.joint_speed),
            frame=args.frame,
            mode=args.mode,
            task=args.task,
            keymap=keymap,
            scene=CheckerScene(checker) if checker is not None else None,
        )
        if pad is not None:
            from ..hands_on.gamepad import GamepadInput

            keys = GamepadInput(c, pad[0], pad[1])
            how = "start quits, B = ESTOP (see docs/hardware.md for the mapping)"
        else:
            how = "q quits, space = ESTOP"
        print(f"jogging at {args.rate:g} Hz in {c.mode} mode ({c.frame} frame); {how}", file=sys.stderr)
        if twin is not None:
            twin.start()
        display = JogDisplay(arm, c)
        session = JogSession(driver, c, keys, twin=twin, names=names, on_step=display.step, on_event=display.event)
        try:
            rep = session.run()
        finally:
            display.close()
        st = driver.joint_state()
    finally:
        if twin is not None:
            twin.stop()
        if keys is not None and hasattr(keys, "close"):
            keys.close()
        if viewer is not None:
            viewer.close()
        driver.close()
    return arm, rep, st


def cmd_jog(args: argparse.Namespace) -> int:
    arm, rep, st = _jog(args)
    out = {
        "periods": rep.periods,
        "setpoints": rep.setpoints,
        "stops": rep.stops,
        "estopped": rep.estopped,
        "q_deg": np.degrees(rep.q),
        "tool_m": arm.fk(rep.q)[:3, 3],
        "board_setpoints": st.detail.get("stream_setpoints"),
        "board_state": st.detail.get("state", st.state.name),
        "max_step_ms": rep.max_step_time * 1e3,
    }
    if args.json:
        print_json(out)
    else:
        print(
            f"{rep.setpoints} setpoints in {rep.periods} periods, {rep.stops} stops"
            + (", ESTOP" if rep.estopped else "")
            + f"; board: {board_summary(st, ('stream_setpoints',), state=True)}; tool at "
            + " ".join(f"{x:.4f}" for x in out["tool_m"])
            + " m"
        )
    return 0


def cmd_teach(args: argparse.Namespace) -> int:
    from ..planning.program import Program

    names = [n.strip() for n in args.names.split(",") if n.strip()]
    arm, rep, st = _jog(args, names)
    if not any(w.move != "io" for w in rep.waypoints):
        print("no waypoint recorded (p: joint move, l: line move); nothing written", file=sys.stderr)
        return 1
    prog = Program.from_waypoints(arm, rep.waypoints, speed=args.program_speed, name=Path(args.output).stem)
    prog.save(args.output)
    print(f"wrote {args.output}: {len(prog.steps)} steps ({', '.join(s.describe() for s in prog.steps)})")
    return 0


def _plan(arm, prog, q_start, speed, loops, checker):
    """Plan the program; with a scene, every move is checked against it (nothing sent yet)."""
    from ..planning.program import plan_program

    return plan_program(arm, prog, q0=q_start, speed=speed, loops=loops, checker=checker)


def cmd_run(args: argparse.Namespace) -> int:
    from ..hands_on.run import run_plan
    from ..hands_on.session import start_pose
    from ..planning.program import Program

    params = load_params(args)
    arm = load_arm(args)
    prog = Program.load(args.program)
    speed = prog.speed if args.speed is None else args.speed
    q_start = _start(args, arm) if args.start is not None else None
    # plan from the first waypoint (or --start) before anything is opened: a refusal moves nothing
    checker = _checker(args, arm)
    plan = _plan(arm, prog, q_start, speed, args.loop, checker)
    print(f"planned {len(plan.segments)} moves, {plan.duration:.2f} s at speed {speed:g}: {plan.summary()}")
    if args.preview:
        from ..viz import ArmViewer

        with ArmViewer(arm) as v:
            v.animate(plan.trajectory())
            v.save_html(args.preview)
        print(f"preview: {args.preview}")
    if args.plan_only:
        return 0
    port = resolve_port(args.port)
    driver = open_driver(params, port)  # the bus driver for a bus arm, else the Mega2560 bridge
    twin = viewer = None
    try:
        confirm_first_move(args, port, driver)
        twin, viewer = _twin(args, driver, arm)
        q0 = start_pose(driver, plan.q0)
        if np.max(np.abs(q0 - plan.q0)) > 1e-3:
            plan = _plan(arm, prog, q0, speed, args.loop, checker)
        if twin is not None:
            twin.start()
        rep = run_plan(driver, plan, twin=twin)
        st = driver.joint_state()
    finally:
        if twin is not None:
            twin.stop()
        if viewer is not None:
            viewer.close()
        driver.close()
    print(f"ran {rep.segments} moves, {rep.setpoints} setpoints in {rep.duration:.2f} s; board: {board_summary(st)}")
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    from ..hands_on.calibrate import run_calibration_cli

    return run_calibration_cli(args)


def cmd_calibrate_kinematics(args: argparse.Namespace) -> int:
    from ..calibration import identify, read_measurements, write_description

    params = load_params(args)
    q, p = read_measurements(args.data, params)
    kinds = tuple(k.strip() for k in args.identify.split(",") if k.strip())
    fit = identify(params, q, p, kinds=kinds)
    if args.json:
        print_json(fit.to_dict())
    else:
        print(fit.report())
    if args.output:
        src = args.params or None
        write_description(fit, args.output, template=src)
        print(f"wrote {args.output}", file=sys.stderr)
    return 0
