"""``arm5 bus scan``, ``arm5 bus set-id``, ``arm5 bus calibrate``, ``arm5 bus verify``: serial bus servos."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..description.bus import MAX_BUS_ID, TICKS_PER_TURN, BusServo
from ..description.params import ArmParams
from ..exceptions import InputError
from ..hardware.drivers import bus_port, driver_port, open_driver
from ..hardware.feetech.bus import FeetechBus
from ..hardware.feetech.calibrate import (
    BusCalibrationError,
    RangeRecorder,
    check_stored,
    fit_joint,
    read_offsets,
    store_on_servo,
    urdf_limits,
    write_calibration,
)
from ..hardware.feetech.driver import MODEL_NUMBERS, check_servo
from ..hardware.feetech.protocol import STS3215, VOLT_PER_COUNT, describe_error, write_register
from ._common import add_params_argument, load_params, print_json

R = STS3215


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bus", help="serial bus servos (Feetech STS3215): scan, set IDs, calibrate, verify")
    bus = p.add_subparsers(dest="bus_command", metavar="BUS_COMMAND", parser_class=type(p))
    bus.required = True

    s = bus.add_parser("scan", help="list the servos that answer on the bus")
    _bus_arguments(s)
    s.add_argument("--ids", default=f"0-{MAX_BUS_ID}", metavar="A-B", help=f"IDs to ping (default 0-{MAX_BUS_ID})")
    s.add_argument("--json", action="store_true", help="print JSON")
    s.set_defaults(func=cmd_scan)

    s = bus.add_parser("set-id", help="give the one servo on the bus a new ID (connect one servo at a time)")
    s.add_argument("new_id", type=int, metavar="NEW_ID", help=f"the new ID (0..{MAX_BUS_ID})")
    _bus_arguments(s)
    s.add_argument("--ids", default=f"0-{MAX_BUS_ID}", metavar="A-B", help="IDs to look for the servo at")
    s.set_defaults(func=cmd_set_id)

    s = bus.add_parser("calibrate", help="record each joint's zero and range by hand, write them to the description")
    _bus_arguments(s)
    s.add_argument(
        "--zero-pose",
        nargs="+",
        type=float,
        metavar="DEG",
        help="the joint angles (deg) of the pose held at the start (default: the URDF's zero pose)",
    )
    s.add_argument("--reverse", action="append", default=[], metavar="JOINT", help="a joint whose tick runs against it")
    s.add_argument("--seconds", type=float, metavar="S", help="record the range for S seconds (default: until Enter)")
    s.add_argument("--keys", metavar="FILE", help="the Enter presses from a file, one per line (default: stdin)")
    s.add_argument("--margin-deg", type=float, default=2.0, metavar="DEG", help="kept off each end of a range")
    s.add_argument(
        "--host-only",
        action="store_true",
        help="keep the calibration on the host: write nothing into the servos' EEPROM",
    )
    s.add_argument("--redo", action="store_true", help="calibrate again although the description is calibrated")
    s.set_defaults(func=cmd_calibrate)

    s = bus.add_parser("verify", help="each joint's servo tick and URDF angle, and the servos' stored calibration")
    _bus_arguments(s)
    s.add_argument("--json", action="store_true", help="print JSON")
    s.set_defaults(func=cmd_verify)


def _bus_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--port", help="the bus's serial port (default: [bus] port of the description)")
    p.add_argument("--baud", type=int, default=None, help="bit rate (default: [bus] baud, else 1000000)")
    add_params_argument(p)


def _bus_params(args: argparse.Namespace) -> ArmParams | None:
    return load_params(args) if getattr(args, "params", None) else None


@contextlib.contextmanager
def _open_bus(args: argparse.Namespace, params: ArmParams | None) -> Iterator[tuple[FeetechBus, object]]:
    """``(bus, emulated bus or None)``: ``--port sim`` starts an emulated bus of the description's
    servos (:func:`~arm5_pin.hardware.feetech.driver.emulated_bus`; without a description, one
    new servo with ID 1) for the command."""
    spec = params.bus if params is not None else None
    if params is not None:
        port = bus_port(params, args.port)
    elif args.port:
        port = args.port
    else:
        raise InputError("--port", "give the bus's serial port (or --arm with a [bus] port)")
    baud = args.baud or (spec.baud if spec else 1_000_000)
    timeout = spec.timeout if spec else 0.05
    sim = None
    if port == "sim":
        from ..hardware.feetech.driver import emulated_bus
        from ..hardware.feetech_sim import FeetechBus as EmulatedBus

        sim = emulated_bus(params) if params is not None and params.has_bus_servos else EmulatedBus(1)
        port = sim.start()
        baud = 1_000_000
    try:
        with FeetechBus(port, baud, timeout=timeout) as bus:
            yield bus, sim
    finally:
        if sim is not None:
            sim.close()


def _ids(text: str) -> list[int]:
    try:
        a, sep, b = text.partition("-")
        lo, hi = int(a), int(b) if sep else int(a)
    except ValueError:
        raise InputError("--ids", f"expected A-B or A, got {text!r}") from None
    if not 0 <= lo <= hi <= MAX_BUS_ID:
        raise InputError("--ids", f"IDs are 0..{MAX_BUS_ID}, got {text!r}")
    return list(range(lo, hi + 1))


def _bus_joints(params: ArmParams) -> dict[str, BusServo]:
    if not params.has_bus_servos:
        raise InputError("--arm", f"{params.source}: the description has no bus servos ([servos.<joint>] bus = ...)")
    return {j.name: j.bus_servo for j in params.joints if j.bus_servo is not None}


# -- scan ---------------------------------------------------------------------------------


def cmd_scan(args: argparse.Namespace) -> int:
    params = _bus_params(args)
    ids = _ids(args.ids)
    rows = []
    with _open_bus(args, params) as (bus, sim):
        found = bus.scan(ids)
        for sid, (answers, damaged) in found.items():
            row: dict[str, object] = {"id": sid, "duplicate": answers > 1 or damaged}
            if not row["duplicate"]:
                row["model_number"] = bus.read(sid, R["model_number"])
                row["firmware"] = f"{bus.read(sid, R['firmware_major'])}.{bus.read(sid, R['firmware_minor'])}"
                row["voltage_v"] = round(bus.read(sid, R["present_voltage"]) * VOLT_PER_COUNT, 1)
                row["position"] = bus.read(sid, R["present_position"])
                row["homing_offset"] = bus.read(sid, R["homing_offset"])
                row["errors"] = describe_error(bus.read(sid, R["status"]))
            rows.append(row)
    by_id = {}
    missing = []
    if params is not None:
        for name, s in _bus_joints(params).items():
            by_id[s.id] = name
            if s.id not in found:
                missing.append({"joint": name, "id": s.id})
    for row in rows:
        row["joint"] = by_id.get(row["id"])
    if args.json:
        print_json({"port": bus.port_name, "servos": rows, "missing": missing})
        return 0
    print(f"{len(rows)} servo(s) on {bus.port_name} at {bus.baud} baud (IDs {ids[0]}..{ids[-1]} pinged)")
    if rows:
        print(f"{'ID':>4}  {'model':>5}  {'firmware':>8}  {'supply':>7}  {'tick':>5}  {'offset':>6}  joint")
    for row in rows:
        joint = row["joint"] or "-"
        if row["duplicate"]:
            print(f"{row['id']:>4}  more than one servo answers this ID (their answers collide)  {joint}")
            continue
        errors = f"  errors: {row['errors']}" if row["errors"] else ""
        print(
            f"{row['id']:>4}  {row['model_number']:>5}  {row['firmware']:>8}  {row['voltage_v']:>5.1f} V  "
            f"{row['position']:>5}  {row['homing_offset']:>6}  {joint}{errors}"
        )
    for m in missing:
        print(f"missing: {m['joint']} (ID {m['id']}) does not answer")
    return 1 if missing or any(r["duplicate"] for r in rows) else 0


# -- set-id -------------------------------------------------------------------------------


def cmd_set_id(args: argparse.Namespace) -> int:
    new = args.new_id
    if not 0 <= new <= MAX_BUS_ID:
        raise InputError("NEW_ID", f"a servo ID is 0..{MAX_BUS_ID}, got {new}")
    params = _bus_params(args)
    with _open_bus(args, params) as (bus, sim):
        found = bus.scan(_ids(args.ids))
        if not found:
            raise InputError("--port", f"no servo answers on {bus.port_name} at {bus.baud} baud")
        if len(found) > 1 or any(a > 1 or d for a, d in found.values()):
            what = ", ".join(f"ID {i}" + (" (more than one)" if a > 1 or d else "") for i, (a, d) in found.items())
            raise InputError(
                "--port",
                f"more than one servo answers ({what}): connect only the servo whose ID you set, one at a time",
            )
        old = next(iter(found))
        if old == new:
            print(f"the servo already has ID {new}")
            return 0
        bus.write(old, R["lock"], 0)
        bus.send(write_register(old, R["id"], new))
        bus.drain(bus.timeout)  # the answer comes from the old or the new ID
        bus.write(new, R["lock"], 1)
        if bus.probe(new) != (1, False) or bus.probe(old)[0]:
            raise InputError("NEW_ID", f"the servo did not take ID {new}: it still answers as ID {old}")
        model = bus.read(new, R["model_number"])
    names = [n for n, v in MODEL_NUMBERS.items() if v == model]
    print(f"ID {old} -> {new} (model number {model}{': ' + ' / '.join(names) if names else ''}); stored in EEPROM")
    return 0


# -- calibrate ----------------------------------------------------------------------------


def _lines(args: argparse.Namespace) -> Iterator[str]:
    if args.keys:
        yield from Path(args.keys).read_text(encoding="utf-8").splitlines()
        return
    yield from sys.stdin


def cmd_calibrate(args: argparse.Namespace) -> int:
    if not args.params:
        raise InputError("--arm", "give the description file to calibrate (it is updated in place)")
    params = load_params(args)
    joints = _bus_joints(params)
    names = list(joints)
    for name in args.reverse:
        if name not in joints:
            raise InputError("--reverse", f"no joint named {name!r} (joints: {', '.join(names)})")
    zero = np.zeros(len(names)) if args.zero_pose is None else np.radians(np.asarray(args.zero_pose, dtype=float))
    if zero.shape != (len(names),):
        raise InputError("--zero-pose", f"expected {len(names)} angles (deg), one per joint, got {len(zero)}")
    if args.port == "sim" and args.zero_pose is not None:
        raise InputError("--zero-pose", "the emulated arm (--port sim) starts in the URDF's zero pose")
    if args.seconds is not None and not (math.isfinite(args.seconds) and args.seconds > 0):
        raise InputError("--seconds", f"must be > 0, got {args.seconds}")
    if not 0 <= args.margin_deg < 45:
        raise InputError("--margin-deg", f"must be 0..45 deg, got {args.margin_deg}")
    calibrated = all(s.calibrated for s in joints.values())
    with _open_bus(args, params) as (bus, sim):
        for name, s in joints.items():
            check_servo(bus, name, s, check_offset=False)
        if calibrated and not args.redo:
            problems = check_stored(bus, joints)
            if problems:
                raise BusCalibrationError(
                    "calibration", "the servos no longer hold this calibration: " + "; ".join(problems) + " (--redo)"
                )
            print(f"{params.source} is calibrated already and the servos hold it: nothing redone (--redo to redo)")
            return 0
        ids = [s.id for s in joints.values()]
        bus.write_values(R["torque_enable"], {i: 0 for i in ids})
        offsets = read_offsets(bus, ids)
        lines = _lines(args)
        pose = " ".join(f"{v:g}" for v in np.degrees(zero))
        if sim is None:
            print(
                f"torque is off: put the arm in the pose {pose} deg ({', '.join(names)}), then press Enter", flush=True
            )
            next(lines, None)
        rec = RangeRecorder(bus, ids, offsets)
        raw_zero = rec.start()
        if sim is not None:  # the emulated arm starts in its zero pose; its hand moves every joint
            print("the emulated bus's hand moves every joint through its URDF range", flush=True)
            for k, (lo, hi) in enumerate(urdf_limits(params)):
                sim.move_joint_by_hand(k, [lo, hi, 0.0], speed=3.0, hold=0.1)  # type: ignore[attr-defined]
            until = sim.hand.idle  # type: ignore[attr-defined]
        elif args.seconds:
            print(f"now move every joint by hand through its whole range, for {args.seconds:g} s", flush=True)
            end = time.monotonic() + args.seconds
            until = lambda: time.monotonic() >= end  # noqa: E731
        else:
            print("now move every joint by hand through its whole range, then press Enter", flush=True)
            done = threading.Event()
            threading.Thread(target=lambda: (next(lines, None), done.set()), daemon=True).start()
            until = done.is_set
        rec.record(until)
        assert rec.low is not None and rec.high is not None
        print(f"recorded {rec.samples} samples")
        limits = urdf_limits(params)
        cals = [
            fit_joint(
                name,
                raw_zero=float(raw_zero[k]),
                raw_min=float(rec.low[k]),
                raw_max=float(rec.high[k]),
                old_offset=offsets[k],
                zero_angle=float(zero[k]),
                direction=-1 if name in args.reverse else 1,
                urdf=limits[k],
                margin=math.radians(args.margin_deg),
                write_servo=not args.host_only,
            )
            for k, name in enumerate(names)
        ]
        write_calibration(params.source, cals, dry_run=True)  # refuse before anything is stored
        if not args.host_only:
            for cal, sid in zip(cals, ids, strict=True):
                store_on_servo(bus, sid, cal)
        write_calibration(params.source, cals)
    for cal in cals:
        print(cal.describe())
    where = "the description only" if args.host_only else "the description and the servos' EEPROM"
    print(f"wrote {params.source} ({where}); check with: arm5 bus verify --arm {params.source}")
    return 0


# -- verify -------------------------------------------------------------------------------


def cmd_verify(args: argparse.Namespace) -> int:
    params = load_params(args)
    joints = _bus_joints(params)
    rows = []
    with _open_bus(args, params) as (bus, sim):
        for name, s in joints.items():
            check_servo(bus, name, s, check_offset=False)
            tick = bus.read(s.id, R["present_position"])
            offset = bus.read(s.id, R["homing_offset"])
            lo_reg, hi_reg = bus.read(s.id, R["min_angle_limit"]), bus.read(s.id, R["max_angle_limit"])
            row: dict[str, object] = {"joint": name, "id": s.id, "tick": tick, "homing_offset": offset}
            problems = []
            if s.calibrated:
                band = s.min_tick - 0.5 * (TICKS_PER_TURN - (s.max_tick - s.min_tick))
                unwrapped = band + (tick - band) % TICKS_PER_TURN
                q = s.angle(unwrapped)
                row["angle_deg"] = round(math.degrees(q), 2)
                spec = params.joints[params.joint_names.index(name)]
                row["range_deg"] = [
                    round(math.degrees(spec.limits.lower), 2),
                    round(math.degrees(spec.limits.upper), 2),
                ]
                if not s.min_tick <= unwrapped <= s.max_tick:
                    problems.append(f"tick {tick} is outside the calibrated range {s.min_tick}..{s.max_tick}")
                if offset != s.homing_offset:
                    problems.append(f"homing offset {offset}, the calibration left {s.homing_offset}")
                fits = 0 <= s.min_tick and s.max_tick <= TICKS_PER_TURN - 1
                if fits and (lo_reg, hi_reg) not in ((s.min_tick, s.max_tick), (0, TICKS_PER_TURN - 1)):
                    problems.append(
                        f"angle-limit registers {lo_reg}..{hi_reg}, the calibration {s.min_tick}..{s.max_tick}"
                    )
            else:
                problems.append("not calibrated (arm5 bus calibrate)")
            row["limit_registers"] = [lo_reg, hi_reg]
            row["problems"] = problems
            rows.append(row)
    if args.json:
        print_json({"port": bus.port_name, "joints": rows})
    else:
        print(f"{'joint':<16}{'ID':>4}{'tick':>7}{'URDF deg':>10}  {'range deg':<18}registers")
        for r in rows:
            angle = f"{r['angle_deg']:>10.2f}" if "angle_deg" in r else f"{'-':>10}"
            rng = "{:.1f}..{:.1f}".format(*r["range_deg"]) if "range_deg" in r else "-"
            regs = f"offset {r['homing_offset']}, limits {r['limit_registers'][0]}..{r['limit_registers'][1]}"
            print(f"{r['joint']:<16}{r['id']:>4}{r['tick']:>7}{angle}  {rng:<18}{regs}")
            for p in r["problems"]:
                print(f"  {r['joint']}: {p}")
    return 1 if any(r["problems"] for r in rows) else 0


# -- status and send on a bus arm (arm5 status / send hand a bus arm over here; arm5 stream is one command) --


def _driver(args: argparse.Namespace, params: ArmParams, *, open: bool = True):
    """The bus arm's driver, chosen and opened as every command does (:func:`open_driver`)."""
    return open_driver(params, driver_port(params, args.port), open=open)


def run_status(args: argparse.Namespace, params: ArmParams) -> int:
    """``arm5 status`` on a bus arm: every servo's feedback, in joint angles and SI units."""
    with _driver(args, params) as arm:
        st = arm.joint_state()
        info = arm.info
    rows = [
        {
            "joint": name,
            "id": i.id,
            "angle_deg": round(math.degrees(st.q_measured[k]), 3),
            "speed_rad_s": round(float(st.velocity[k]), 4),
            "load": round(float(st.load[k]), 3),
            "temperature_c": float(st.temperature[k]),
            "voltage_v": round(float(st.voltage[k]), 2),
            "current_a": round(float(st.current[k]), 4),
            "faults": [f.kind for f in st.faults if f.joint == name],
        }
        for k, (name, i) in enumerate(zip(params.joint_names, info, strict=True))
    ]
    if args.json:
        print_json({"state": st.state.value, "port": arm.port_name, "joints": rows})
        return 0
    print(f"feetech bus on {arm.port_name}, {len(rows)} servos, state {st.state.value}")
    print(f"{'joint':<16}{'ID':>4}{'deg':>9}{'rad/s':>8}{'load %':>8}{'deg C':>7}{'V':>6}{'A':>7}  faults")
    for r in rows:
        faults = ", ".join(r["faults"]) or "-"
        print(
            f"{r['joint']:<16}{r['id']:>4}{r['angle_deg']:>9.2f}{r['speed_rad_s']:>8.3f}{r['load'] * 100:>8.1f}"
            f"{r['temperature_c']:>7.0f}{r['voltage_v']:>6.1f}{r['current_a']:>7.3f}  {faults}"
        )
    return 0


def run_send(args: argparse.Namespace, params: ArmParams) -> int:
    """``arm5 send`` on a bus arm: torque on where the arm is, then the move (the servos measure
    their position, so the first move starts from it: no jump, no question)."""
    q = np.array(args.q, dtype=float)
    if q.shape != (params.n_joints,):
        raise InputError("q", f"expected {params.n_joints} joint values, got {len(args.q)}")
    if args.deg:
        q = np.radians(q)
    arm = _driver(args, params, open=False)
    arm.ticks(q)  # checked against the calibrated range before the port is opened
    with arm:
        arm.open()
        q_from = arm.last_pose()
        print(
            "moving from the measured pose " + " ".join(f"{v:.1f}" for v in np.degrees(q_from)) + " deg",
            file=sys.stderr,
        )
        if args.one_by_one:
            target = q_from.copy()
            arm.enable()
            for j in range(params.n_joints):
                target[j] = q[j]
                arm.move_to(target, args.duration)
                arm.wait_settled()
        else:
            arm.enable()
            arm.move_to(q, args.duration)
        st = arm.wait_settled()
    print("measured " + " ".join(f"{v:.1f}" for v in np.degrees(st.q_measured)) + " deg")
    return 0
