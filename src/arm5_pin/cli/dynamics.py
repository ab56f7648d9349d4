"""``arm5 torque``, ``arm5 payload``, ``arm5 size-servos``: what the servos must give and what they can carry."""

from __future__ import annotations

import argparse

import numpy as np

from ..dynamics.capacity import margin_workspace, payload_reach, size_servos
from ..dynamics.check import check_pose, check_torque
from ..exceptions import InputError
from ..trajectory import from_samples, read_csv
from ._common import add_joint_arguments, add_params_argument, joint_values, load_arm, print_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "torque", help="joint torque, servo margin and current holding a pose, or along a trajectory CSV"
    )
    add_joint_arguments(p, optional=True)
    p.add_argument("--csv", metavar="FILE.csv", dest="file", help="a trajectory (t and one column per joint)")
    p.add_argument("--payload", type=float, metavar="KG", help="payload at the tool (kg; default: the description's)")
    p.add_argument("--json", action="store_true", help="print JSON (SI units)")
    add_params_argument(p)
    p.set_defaults(func=cmd_torque)

    p = sub.add_parser("payload", help="the largest payload at each reach (table and plot), from the servo models")
    p.add_argument("--bins", type=int, default=10, help="reach bins (default 10)")
    p.add_argument("--samples", type=int, default=20000, help="configurations sampled (default 20000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the configurations (default 0)")
    p.add_argument("--png", metavar="FILE.png", help="write the payload-reach plot")
    p.add_argument(
        "--workspace",
        metavar="DIR",
        help="also write the workspace coloured by the worst servo's holding margin (margin_side.png, margin_top.png)",
    )
    p.add_argument(
        "--payload", type=float, metavar="KG", help="payload of the --workspace plot (kg; default: the description's)"
    )
    p.add_argument("--json", action="store_true", help="print JSON (SI units)")
    add_params_argument(p)
    p.set_defaults(func=cmd_payload)

    p = sub.add_parser("size-servos", help="which catalogue servo each joint needs for a payload, with its margin")
    p.add_argument("--payload", type=float, default=0.0, metavar="KG", help="payload at the tool (kg, default 0)")
    p.add_argument("--voltage", type=float, metavar="V", help="supply voltage (default: each servo's datasheet one)")
    p.add_argument("--margin", type=float, default=0.0, help="torque reserve asked for, as a fraction (default 0)")
    p.add_argument("--usable", type=float, default=1.0, help="share of the stall torque a servo may use (default 1)")
    p.add_argument("--samples", type=int, default=20000, help="configurations sampled (default 20000)")
    p.add_argument("--json", action="store_true", help="print JSON (SI units)")
    add_params_argument(p)
    p.set_defaults(func=cmd_size_servos)


def _table(header: list[str], rows: list[list[str]]) -> None:
    widths = [max(len(r[c]) for r in [header, *rows]) for c in range(len(header))]
    for r in [header, *rows]:
        print(
            "  ".join(cell.rjust(w) if k else cell.ljust(w) for k, (cell, w) in enumerate(zip(r, widths, strict=True)))
        )


def cmd_torque(args: argparse.Namespace) -> int:
    arm = load_arm(args)
    if args.payload is not None:
        arm.set_payload(args.payload)
    if args.file and args.q:
        raise InputError("q", "give joint values or --csv, not both")
    if args.file:
        t, q = read_csv(args.file, arm.joint_names)
        report = check_torque(arm, from_samples(t, q))
        what = f"along {args.file} ({t[-1] - t[0]:.3g} s)"
    else:
        if not args.q:
            raise InputError("q", f"give {arm.nq} joint values (or --csv FILE)")
        q = joint_values(args.q, arm, args.deg)
        report = check_pose(arm, q)
        what = "holding still"
    peak = np.abs(report.torque).max(axis=0)
    k_worst = [int(np.nanargmin(report.margins[:, j])) if report.servo_names[j] else 0 for j in range(arm.nq)]
    rows = []
    for j, name in enumerate(arm.joint_names):
        servo = report.servo_names[j]
        k = k_worst[j]
        rows.append(
            {
                "joint": name,
                "torque_nm": float(report.torque[k, j]) if servo else float(peak[j]),
                "peak_torque_nm": float(peak[j]),
                "servo": servo,
                "available_nm": float(report.available[k, j]) if servo else None,
                "margin": float(report.margins[k, j]) if servo else None,
                "time_s": float(report.t[k]) if servo else None,
                "current_a": float(report.current[:, j].max()),
            }
        )
    if args.json:
        print_json(
            {
                "ok": report.success,
                "what": what,
                "payload_kg": arm.payload[0],
                "joints": rows,
                "worst_joint": report.worst_joint,
                "margin": None if report.worst_joint is None else report.margin,
                "peak_supply_current_a": report.peak_supply_current,
                "supply_limit_a": report.supply_limit,
            }
        )
        return 0 if report.success else 1
    print(f"{arm.params.name}: {what}, payload {arm.payload[0]:g} kg")
    header = ["joint", "torque N m", "servo", "gives N m", "margin %", "at s", "current A"]
    table = [
        [
            r["joint"],
            f"{r['torque_nm']:.4f}",
            r["servo"] or "-",
            "-" if r["servo"] is None else f"{r['available_nm']:.4f}",
            "-" if r["servo"] is None else f"{100 * r['margin']:.1f}",
            "-" if r["servo"] is None else f"{r['time_s']:.3f}",
            f"{r['current_a']:.3f}",
        ]
        for r in rows
    ]
    _table(header, table)
    print(report.summary())
    return 0 if report.success else 1


def cmd_payload(args: argparse.Namespace) -> int:
    arm = load_arm(args)
    if args.payload is not None and not args.workspace:
        raise InputError("payload", "applies to the --workspace plot (the payload-reach curve is the largest payload)")
    curve = payload_reach(arm, bins=args.bins, samples=args.samples, seed=args.seed)
    margins = None
    if args.workspace:
        if args.payload is not None:
            arm.set_payload(args.payload)
        margins = margin_workspace(arm, samples=args.samples, seed=args.seed)
        paths = margins.plot(args.workspace)
    if args.png:
        curve.plot(args.png)
    if args.json:
        out = {
            "reach_m": curve.reach.tolist(),
            "payload_kg": [None if np.isnan(x) else float(x) for x in curve.payload],
            "q_rad": [None if np.isnan(r).any() else r.tolist() for r in curve.q],
            "samples": curve.samples.tolist(),
        }
        if margins is not None:
            out["workspace"] = {
                "payload_kg": margins.payload_kg,
                "holdable_fraction": margins.holdable,
                "worst_margin": float(margins.margin.min()),
                "files": [str(x) for x in paths],
            }
        print_json(out)
        return 0
    print(f"{arm.params.name}: the largest payload held at each reach ({args.samples} configurations)")
    rows = [
        [f"{r:.3f}", "-" if np.isnan(p) else ("inf" if np.isinf(p) else f"{1e3 * p:.0f}"), str(n)]
        for r, p, n in zip(curve.reach, curve.payload, curve.samples, strict=True)
    ]
    _table(["reach m", "payload g", "samples"], rows)
    if args.png:
        print(f"wrote {args.png}")
    if margins is not None:
        print(
            f"with {1e3 * margins.payload_kg:.0f} g every servo holds in {100 * margins.holdable:.1f} % of the sampled "
            f"workspace (worst margin {100 * float(margins.margin.min()):.0f} %); wrote "
            + ", ".join(str(x) for x in paths)
        )
    return 0


def cmd_size_servos(args: argparse.Namespace) -> int:
    arm = load_arm(args)
    choices = size_servos(
        arm, args.payload, voltage=args.voltage, margin=args.margin, usable_fraction=args.usable, samples=args.samples
    )
    if args.json:
        print_json(
            [
                {
                    "joint": c.joint,
                    "torque_nm": c.torque,
                    "q_rad": c.q.tolist(),
                    "servo": c.servo,
                    "stall_torque_nm": None if c.servo is None else c.stall_torque,
                    "margin": None if c.servo is None else c.margin,
                }
                for c in choices
            ]
        )
        return 0 if all(c.servo for c in choices) else 1
    volts = f"{args.voltage:g} V" if args.voltage is not None else "each servo's datasheet voltage"
    print(f"{arm.params.name}: payload {args.payload:g} kg, {volts}, reserve {100 * args.margin:g} %")
    rows = [
        [
            c.joint,
            f"{c.torque:.4f}",
            c.servo or "none strong enough",
            "-" if c.servo is None else f"{c.stall_torque:.4f}",
            "-" if c.servo is None else f"{100 * c.margin:.1f}",
        ]
        for c in choices
    ]
    _table(["joint", "holding N m", "servo", "stall N m", "margin %"], rows)
    return 0 if all(c.servo for c in choices) else 1
