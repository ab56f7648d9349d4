"""``arm5 ik``: inverse kinematics of a tool position (and approach axis, roll) from the command line."""

from __future__ import annotations

import argparse
import math

import numpy as np

from ..ik import MODES, closed_form_solver, solve_ik
from ._common import add_params_argument, load_arm, print_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "ik",
        help="inverse kinematics: joint angles for a tool position (+ approach, roll)",
        description="Joint angles that put tool0 at X Y Z (m), optionally with the approach "
        "axis (z of tool0) along AX AY AZ and a roll about it. Exit code 1 when "
        "the target cannot be met, with the reason.",
    )
    # three positionals, not one with nargs=3: argparse cannot format a tuple metavar of a positional
    for axis in "xyz":
        p.add_argument(axis, type=float, metavar=axis.upper(), help=f"tool position, {axis} (m)")
    p.add_argument(
        "--approach",
        nargs=3,
        type=float,
        metavar=("AX", "AY", "AZ"),
        help="approach axis, a unit vector (within 1e-3; it is normalised); implies position+axis",
    )
    p.add_argument("--roll", type=float, help="roll about the approach axis (rad, or degrees with --deg)")
    p.add_argument(
        "--mode",
        choices=("position", "position+axis", "pose"),
        help="task (default: position, or position+axis with --approach); pose = position+axis with --roll",
    )
    p.add_argument("--q0", nargs="+", type=float, metavar="Q", help="reference configuration (rad, or deg with --deg)")
    p.add_argument("--all", action="store_true", help="every closed-form solution, not only the nearest")
    p.add_argument("--tol", type=float, default=1e-6, help="position (m) and orientation (rad) tolerance")
    p.add_argument("--deg", action="store_true", help="angles in and out in degrees")
    p.add_argument("--json", action="store_true", help="print JSON")
    add_params_argument(p)
    p.set_defaults(func=cmd_ik)


def cmd_ik(args: argparse.Namespace) -> int:
    arm = load_arm(args)
    mode = args.mode or ("position+axis" if args.approach is not None else "position")
    if mode not in MODES:  # pragma: no cover - argparse restricts it
        raise ValueError(f"--mode: unknown {mode!r}")
    if mode == "pose":  # the full pose is the position, the approach axis and the roll about it
        if args.approach is None or args.roll is None:
            raise ValueError("--mode pose: needs --approach and --roll")
        mode = "position+axis"
    if mode == "position" and (args.approach is not None or args.roll is not None):
        raise ValueError("--mode position: --approach and --roll need --mode position+axis")
    if mode == "position+axis" and args.approach is None:
        raise ValueError("--approach: required for --mode position+axis")
    conv = math.radians if args.deg else float
    q0 = None
    if args.q0 is not None:
        if len(args.q0) != arm.nq:
            raise ValueError(f"--q0: expected {arm.nq} values, got {len(args.q0)}")
        q0 = np.array([conv(v) for v in args.q0])
    roll = None if args.roll is None else conv(args.roll)
    approach = None
    if args.approach is not None:
        approach = np.array(args.approach, dtype=float)
        n = float(np.linalg.norm(approach))
        if math.isfinite(n) and abs(n - 1.0) <= 1e-3:  # typed with a few digits: normalise
            approach = approach / n
    r = solve_ik(
        arm,
        np.array([args.x, args.y, args.z]),
        mode,
        q0,
        approach=approach,
        roll=roll,
        tol_position=args.tol,
        tol_orientation=args.tol,
    )
    solutions = [r.q]
    cf = closed_form_solver(arm)
    if args.all and r.success and cf is not None and mode != "position":
        T = arm.fk(r.q)
        if mode == "pose" or roll is not None:
            sols = cf.solve_pose(T, q0=r.q)
        elif cf.axis_closed_form:  # (else the roll moves the tool: no closed form for this mode)
            sols = cf.solve(T[:3, 3], T[:3, :3] @ arm.approach_axis, q0=r.q)
        else:
            sols = []
        if len(sols):
            solutions = list(sols)
    out_q = [np.degrees(s) if args.deg else s for s in solutions]
    unit = "deg" if args.deg else "rad"
    if args.json:
        d = r.as_dict()
        d["solutions"] = [s.tolist() for s in out_q]
        d["angle_unit"] = unit
        print_json(d)
    else:
        print(f"{r.status.value}: {r.message}")
        for k, s in enumerate(out_q):
            label = "q" if len(out_q) == 1 else f"q[{k}]"
            print(f"{label} [{unit}] = " + " ".join(f"{v: .6f}" for v in s))
        pe, oe = r.position_error, r.orientation_error
        print(f"position error [m] = {pe:.3e}   orientation error [rad] = {oe:.3e}")
    return 0 if r.success else 1
