"""``arm5 sim``, ``arm5 send``, ``arm5 stream``, ``arm5 status``, ``arm5 firmware-config``."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from ..exceptions import InputError
from ..hardware.driver import JointState, ServoDriver
from ..hardware.drivers import check_angles, driver_port, open_driver
from ..hardware.emulator import EmulatedBoard
from ..hardware.firmware_config import firmware_config_header
from ..hardware.ports import SIM, is_emulated, open_bridge, register_sim, resolve_port, unregister_sim
from ..hardware.servo import ServoMap
from ..trajectory import read_csv
from ._common import (
    add_joint_arguments,
    add_params_argument,
    ensure_writable_file,
    load_params,
    print_json,
    to_jsonable,
    write_text,
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="start the emulated board (or servo bus) and print its serial port")
    p.add_argument(
        "--bus",
        choices=("mega", "feetech"),
        default="mega",
        help="what to emulate: the Mega2560 board (default) or a Feetech STS3215 bus, one servo per joint",
    )
    p.add_argument("--vcd", metavar="FILE", help="also write a VCD trace of the servo pins")
    p.add_argument(
        "--eeprom",
        metavar="FILE",
        help="keep the board's EEPROM (the remembered pose) in this file between runs",
    )
    p.add_argument(
        "--seconds", type=float, default=0.0, help="stop after this many seconds (default: run until Ctrl-C)"
    )
    add_params_argument(p)
    p.set_defaults(func=cmd_sim)

    p = sub.add_parser("send", help="move the arm to one pose (enables the outputs)")
    _port(p)
    add_joint_arguments(p)
    p.add_argument("--duration", type=float, default=1.0, metavar="S", help="ramp time (s, default 1)")
    p.add_argument(
        "--one-by-one", action="store_true", help="enable and move one joint at a time (joint1 first), each to the end"
    )
    add_yes_argument(p)
    add_params_argument(p)
    p.set_defaults(func=cmd_send)

    p = sub.add_parser(
        "stream",
        help="stream a joint trajectory from a CSV file (t,joint1..joint5) to the Mega2560 board or the servo bus",
    )
    _port(p)
    p.add_argument("file", metavar="FILE.csv", help="CSV with header t,joint1,...; s and rad")
    p.add_argument(
        "--rate", type=float, default=None, metavar="HZ", help="setpoint rate (Hz; default: from the file's time step)"
    )
    p.add_argument("--twin", action="store_true", help="show the live twin in a meshcat viewer")
    p.add_argument(
        "--force",
        action="store_true",
        help="stream even when the predicted peak supply current exceeds the description's [power] current_a",
    )
    add_yes_argument(p)
    add_params_argument(p)
    p.set_defaults(func=cmd_stream)

    p = sub.add_parser("status", help="print the board's state, pulse widths and counters")
    _port(p)
    p.add_argument("--json", action="store_true", help="print JSON")
    add_params_argument(p)
    p.set_defaults(func=cmd_status)

    p = sub.add_parser("firmware-config", help="write the firmware's configuration header")
    p.add_argument("-o", "--output", metavar="PATH", help="output file (default: stdout)")
    add_params_argument(p)
    p.set_defaults(func=cmd_firmware_config)


def _port(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", required=True, help="serial port (e.g. /dev/ttyACM0), 'auto' (the one arm board) or 'sim'")


def cmd_sim(args: argparse.Namespace) -> int:
    if args.bus == "feetech":
        return _sim_feetech(args)
    print("building the firmware and the emulator (in ~/.cache/arm5-pin) ...", file=sys.stderr)
    params = load_params(args) if args.params else None
    if args.vcd:
        ensure_writable_file(args.vcd, "--vcd")
    if args.eeprom:
        ensure_writable_file(args.eeprom, "--eeprom")
    board = EmulatedBoard(params, vcd=args.vcd, max_seconds=args.seconds or 3600.0, eeprom=args.eeprom)
    port = board.start()
    entry = register_sim(port, eeprom=args.eeprom)
    try:
        print(port, flush=True)
        kept = f"; EEPROM in {args.eeprom}" if args.eeprom else ""
        print(
            f"emulated Mega2560 running{kept}; connect with: arm5 status --port {port} (or --port auto)   "
            "(Ctrl-C stops)",
            file=sys.stderr,
            flush=True,
        )
        end = time.monotonic() + args.seconds if args.seconds else math.inf
        while board.running and time.monotonic() < end:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        unregister_sim(entry)
        board.close()
    return 0


def _sim_feetech(args: argparse.Namespace) -> int:
    """``arm5 sim --bus feetech``: serve an emulated STS3215 bus until Ctrl-C or ``--seconds``."""
    from ..hardware.feetech.driver import emulated_bus
    from ..hardware.feetech_sim import FeetechBus

    if args.vcd:
        raise InputError("--vcd", "traces the Mega's servo pins; the Feetech bus has none")
    if args.eeprom:
        ensure_writable_file(args.eeprom, "--eeprom")
    params = load_params(args)
    kw = {"eeprom": args.eeprom, "max_seconds": args.seconds or 3600.0}
    if not params.has_bus_servos:  # one new servo per joint, IDs 1..n
        bus = FeetechBus(params, **kw)
    elif args.eeprom and Path(args.eeprom).exists():  # the stored EEPROM holds the IDs and offsets now
        servos = [j.bus_servo for j in params.joints]
        mounting = [(s.zero_tick + s.homing_offset, s.direction) for s in servos]
        bus = FeetechBus(params, ids=[s.id for s in servos], mounting=mounting, **kw)
    else:  # the description's servos: their IDs, homing offsets, zero ticks and directions
        bus = emulated_bus(params, **kw)
    port = bus.start()
    entry = register_sim(port, eeprom=args.eeprom, kind="feetech")
    try:
        print(port, flush=True)
        ids = ", ".join(f"{name}={s.id}" for name, s in zip(params.joint_names, bus.servos, strict=True))
        kept = f"; EEPROM in {args.eeprom}" if args.eeprom else ""
        print(
            f"emulated Feetech STS3215 bus at 1000000 baud, servo IDs {ids}{kept}   (Ctrl-C stops)",
            file=sys.stderr,
            flush=True,
        )
        while bus.running:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        unregister_sim(entry)
        bus.close()
    return 0


def add_yes_argument(p: argparse.ArgumentParser) -> None:
    """``--yes``: no question before a first move from a pose the board does not know."""
    p.add_argument(
        "--yes", action="store_true", help="do not ask before a first move from a pose the board does not know"
    )


def confirm_first_move(args: argparse.Namespace, port: str, driver: ServoDriver) -> None:
    """Warn (and on a real port ask) when the board will take the first pose at once."""
    from ..hardware.first_move import check_first_move

    if driver.joint_state().q_command is None:  # no pose on the outputs
        check_first_move(driver, _confirm(args, port))


#: The stream counters of a board's report, and how a summary names them.
COUNTERS = {"stream_setpoints": "setpoints", "stream_gaps": "gaps", "watchdog_trips": "watchdog trips"}


def board_summary(st: JointState, counters: tuple[str, ...] = tuple(COUNTERS), *, state: bool = False) -> str:
    """``"[<state>, ]<n> setpoints, <n> gaps, <n> watchdog trips"``: the hardware's own state and
    stream counters where it reports them (:attr:`JointState.detail`), else its state."""
    d = st.detail
    parts = [str(d.get("state", st.state.name))] if state else []
    parts += [f"{d[k]} {COUNTERS[k]}" for k in counters if k in d]
    return ", ".join(parts) or str(d.get("state", st.state.name))


def _confirm(args: argparse.Namespace, port: str):
    """The question before a first move from an unknown pose: asked on a real port (``--yes``
    skips it); an emulated board goes on after the warning."""

    def confirm(message: str) -> bool:
        print(f"warning: {message}", file=sys.stderr)
        if args.yes or is_emulated(port):
            return True
        if not sys.stdin.isatty():
            print("not confirmed (no terminal to ask): run again with --yes to move anyway", file=sys.stderr)
            return False
        answer = input("move anyway? [y/N] ").strip().lower()
        return answer in ("y", "yes")

    return confirm


def cmd_send(args: argparse.Namespace) -> int:
    params = load_params(args)
    if params.has_bus_servos:  # the servos are on a serial bus: arm5 bus
        from .bus import run_send

        return run_send(args, params)
    servo = ServoMap(params)
    q = np.array(args.q, dtype=float)
    if q.shape != (servo.n_joints,):
        raise ValueError(f"q: expected {servo.n_joints} joint values, got {len(args.q)}")
    if args.deg:
        q = np.radians(q)
    pulses = servo.pulse_us(q)  # checks the limits before the port is opened
    port = resolve_port(args.port)
    from ..hardware.first_move import first_move
    from ..hardware.protocol import PoseSource

    with open_bridge(port, params) as driver:
        done = first_move(driver, q, args.duration, one_by_one=args.one_by_one, confirm=_confirm(args, port))
        if done.q_from is not None:
            remembered = done.source == PoseSource.REMEMBERED
            what = "remembers (saved when it was last disabled or held)" if remembered else "holds"
            print(
                f"ramping from the pose the board {what}: "
                + " ".join(f"{v:.1f}" for v in np.degrees(done.q_from))
                + " deg",
                file=sys.stderr,
            )
        if port == SIM:  # the emulator stops with this command: let the ramp run (by its clock)
            driver.wait_settled()
        print("sent " + " ".join(f"{p:.1f}" for p in pulses) + " us")
    return 0


def cmd_stream(args: argparse.Namespace) -> int:
    """``arm5 stream``: the CSV's setpoints through the arm's driver (the Mega2560 bridge, or the
    Feetech bus for a bus arm: :func:`~arm5_pin.hardware.drivers.open_driver`), with the same
    options and the same report on both; the measured tracking error where the servos measure."""
    params = load_params(args)
    t, q = read_csv(args.file, params.joint_names)
    if len(t) < 2:
        raise InputError("FILE.csv", f"{args.file}: needs at least two samples")
    check_angles(params, q)  # every sample checked before a port is opened
    rate = args.rate or 1.0 / float(np.median(np.diff(t)))
    n = len(t)
    twin = viewer = None

    def progress(k: int, total: int) -> None:
        if twin is not None:  # the twin samples and draws in threads of its own
            twin.command(q[k - 1])
        if k == total or k % max(1, int(rate)) == 0:
            print(f"\r  {k}/{total} setpoints", end="", file=sys.stderr, flush=True)

    port = driver_port(params, args.port)
    with open_driver(params, port) as driver:
        try:
            confirm_first_move(args, port, driver)
            if args.twin:  # measured positions where the servos measure them, solid; commanded, the ghost
                from ..kinematics import Arm
                from .hands_on import _twin

                twin, viewer = _twin(args, driver, Arm(params))
            driver.enable()
            driver.move_to(q[0], 2.0)
            driver.wait_settled()
            if twin is not None:
                twin.start()
            report = driver.stream((t, q), rate, progress=progress, force=args.force)
            print(file=sys.stderr)
            st = driver.wait_settled()
        finally:
            if twin is not None:
                twin.stop()
            if viewer is not None:
                viewer.close()
    clock = "the board's clock" if report.clock == "board" else "the host's clock"
    if twin is not None:
        errs = [s.max_error_deg for s in twin.samples if s.error is not None]
        print(
            f"twin: {len(twin.samples)} samples at {twin.rate():.1f} Hz ({clock}), {twin.drawn} drawn, "
            f"largest tracking error {max(errs, default=float('nan')):.1f} deg"
            + ("" if (w := twin.smallest_margin()) is None else f", smallest torque margin {100 * w[1]:.0f} % ({w[0]})")
            + f" ({twin.source})"
        )
    measured = ""
    if report.max_tracking_error is not None:
        measured = f"; largest measured tracking error {math.degrees(report.max_tracking_error):.1f} deg"
    print(
        f"streamed {report.setpoints} of {n} setpoints at {report.rate_hz:.1f} Hz by {clock} "
        f"(requested {rate:.1f} Hz), {report.retries} retries, longest round trip "
        f"{report.max_rtt * 1e3:.1f} ms{measured}; board: {board_summary(st)}, {len(st.faults)} faults"
    )
    return 0


def cmd_status(args: argparse.Namespace) -> int:
    params = load_params(args)
    if params.has_bus_servos:  # the servos are on a serial bus: arm5 bus
        from .bus import run_status

        return run_status(args, params)
    with open_bridge(args.port, params) as board:
        d = dict(board.joint_state().detail)  # the board's raw STATUS
        info = board.info
    flags = d.pop("flag_names")
    d.pop("retries")  # the host's count, not the board's
    if args.json:
        print_json(to_jsonable(d))
        return 0
    assert info is not None
    major, minor = info.firmware_version
    print(
        f"protocol {info.protocol_version}, firmware {major}.{minor}, {info.n_joints} joints, "
        f"{info.baud} baud, watchdog {info.watchdog * 1e3:.0f} ms ({info.watchdog_action})"
    )
    print(f"state {d['state']}, flags {flags}, uptime {d['uptime']:.3f} s, last error {d['last_error']}")
    print("pulse (us): " + " ".join(f"{p:.1f}" for p in d["pulse_us"]))
    print(
        f"frames {d['rx_frames']}, crc errors {d['crc_errors']}, length errors {d['length_errors']}, "
        f"framing errors {d['framing_errors']}, unknown commands {d['unknown_commands']}, "
        f"range errors {d['range_errors']}, state errors {d['state_errors']}, duplicates {d['duplicates']}"
    )
    print(f"stream: {d['stream_setpoints']} setpoints, {d['stream_gaps']} gaps, {d['watchdog_trips']} watchdog trips")
    return 0


def cmd_firmware_config(args: argparse.Namespace) -> int:
    text = firmware_config_header(load_params(args))
    if args.output:
        print(f"wrote {write_text(args.output, text, '--output')}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0
