"""``arm5 urdf``, ``arm5 check``, ``arm5 fk``, ``arm5 jacobian``, ``arm5 velocity``."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ..description.urdf import urdf_from_params
from ..kinematics.crosscheck import cross_validate
from ._common import (
    add_joint_arguments,
    add_params_argument,
    format_matrix,
    joint_values,
    load_arm,
    load_params,
    print_json,
    warn_outside_limits,
    write_text,
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("urdf", help="write the URDF generated from the arm description")
    p.add_argument("-o", "--output", metavar="PATH", help="output file (default: stdout)")
    add_params_argument(p)
    p.set_defaults(func=cmd_urdf)

    p = sub.add_parser("check", help="cross-validate Pinocchio against the paper's equations")
    p.add_argument("--samples", type=int, default=2000, help="random configurations (default 2000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the configurations (default 0)")
    p.add_argument("--json", action="store_true", help="print JSON")
    add_params_argument(p)
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("fk", help="forward kinematics: pose of tool0 (or of every link)")
    add_joint_arguments(p)
    p.add_argument("--frames", action="store_true", help="every link frame, not only tool0")
    p.add_argument("--json", action="store_true", help="print JSON")
    add_params_argument(p)
    p.set_defaults(func=cmd_fk)

    p = sub.add_parser("jacobian", help="geometric Jacobian of tool0 (6 x n, linear rows first)")
    add_joint_arguments(p)
    p.add_argument(
        "--reference",
        choices=("world_aligned", "local", "world"),
        default="world_aligned",
        help="world_aligned (default) is the paper's Eq. 14",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    add_params_argument(p)
    p.set_defaults(func=cmd_jacobian)

    p = sub.add_parser("velocity", help="tool velocity for given joint rates (Eq. 11)")
    add_joint_arguments(p)
    p.add_argument(
        "--qd", nargs="+", type=float, required=True, metavar="QD", help="joint rates (rad/s, or deg/s with --deg)"
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    add_params_argument(p)
    p.set_defaults(func=cmd_velocity)


def cmd_urdf(args: argparse.Namespace) -> int:
    params = load_params(args)
    text = urdf_from_params(params) if params.urdf is None else params.urdf.text
    if args.output:
        path = write_text(args.output, text, "--output")
        print(f"wrote {path}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    if args.samples < 1:
        raise ValueError(f"--samples: must be at least 1, got {args.samples}")
    report = cross_validate(load_arm(args), samples=args.samples, seed=args.seed)
    if args.json:
        print_json(report.as_dict())
    else:
        print(f"cross-validation over {report.samples} random configurations (seed {report.seed})")
        width = max(len(c.name) for c in report.comparisons)
        for c in report.comparisons:
            status = "ok" if c.ok else "FAIL"
            print(f"  {c.name:<{width}}  {c.error:9.2e} {c.unit:<15} (tol {c.tolerance:.0e})  {status}")
        for s in report.skipped:
            print(f"  skipped: {s}")
        print("all comparisons within tolerance" if report.success else "SOME COMPARISONS FAILED")
    return 0 if report.success else 1


def cmd_fk(args: argparse.Namespace) -> int:
    arm = load_arm(args)
    q = joint_values(args.q, arm, args.deg)
    warn_outside_limits(arm, q)
    names = arm.link_frames if args.frames else [arm.tool_frame]
    poses = arm.frame_poses(q, names)
    if args.json:
        out = {"q_rad": q, "frames": {n: {"position_m": T[:3, 3], "rotation": T[:3, :3]} for n, T in poses.items()}}
        if not args.frames:
            tool = poses[arm.tool_frame]
            out = {"q_rad": q, "position_m": tool[:3, 3], "rotation": tool[:3, :3]}
        print_json(out)
        return 0
    for name, T in poses.items():
        x, y, z = np.round(T[:3, 3], 6) + 0.0  # + 0.0: no "-0.000000"
        print(f"{name}: position [m] = ({x:.6f}, {y:.6f}, {z:.6f})")
        print("  rotation:")
        print(format_matrix(T[:3, :3]))
    return 0


def cmd_jacobian(args: argparse.Namespace) -> int:
    arm = load_arm(args)
    q = joint_values(args.q, arm, args.deg)
    warn_outside_limits(arm, q)
    J = arm.jacobian(q, args.reference)
    if args.json:
        print_json(
            {
                "q_rad": q,
                "reference": args.reference,
                "jacobian": J,
                "rows": ["vx", "vy", "vz", "wx", "wy", "wz"],
                "units": "m/rad (rows 1-3), rad/rad (rows 4-6)",
            }
        )
        return 0
    print(f"Jacobian of {arm.tool_frame}, reference {args.reference} (rows vx vy vz [m/rad], wx wy wz [rad/rad]):")
    print(format_matrix(J))
    return 0


def cmd_velocity(args: argparse.Namespace) -> int:
    arm = load_arm(args)
    q = joint_values(args.q, arm, args.deg)
    qd = joint_values(args.qd, arm, args.deg, field="qd")
    warn_outside_limits(arm, q)
    twist = arm.velocity(q, qd)
    if args.json:
        print_json({"q_rad": q, "qd_rad_s": qd, "linear_velocity": twist.linear, "angular_velocity": twist.angular})
        return 0
    v, w = twist.linear, twist.angular
    print(f"linear velocity  [m/s]   = ({v[0]:.6f}, {v[1]:.6f}, {v[2]:.6f})   |v| = {np.linalg.norm(v):.6f}")
    print(f"angular velocity [rad/s] = ({w[0]:.6f}, {w[1]:.6f}, {w[2]:.6f})   |w| = {np.linalg.norm(w):.6f}")
    return 0
