"""``arm5 view`` (the live meshcat viewer) and ``arm5 animate`` (a motion as a static HTML page)."""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from ..trajectory import PROFILES, plan_move, read_csv
from ._common import (
    add_joint_arguments,
    add_params_argument,
    check_motion_within_limits,
    ensure_writable_file,
    joint_values,
    load_arm,
    warn_outside_limits,
)
from .collision import add_scene_argument, load_scene


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="show the arm in the browser (meshcat on 127.0.0.1) and print its URL")
    add_joint_arguments(p, optional=True)
    p.add_argument("--port", type=int, default=None, help="web port (default: first free from 7000)")
    p.add_argument("--frames", action="store_true", help="draw the DH frames as axis triads")
    p.add_argument("--png", metavar="FILE", help="also write a screenshot (headless chromium)")
    add_scene_argument(p, ": drawn, links in collision at Q shown red (the pairs on stderr)")
    p.add_argument(
        "--exit-after",
        type=float,
        default=None,
        metavar="S",
        help="stop the viewer after S seconds (default: run until Ctrl-C)",
    )
    add_params_argument(p)
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("animate", help="animate a motion: a static HTML page (--out) or the live viewer")
    p.add_argument("csv", nargs="?", metavar="CSV", help="trajectory file with header t,joint1..joint5 (s, rad)")
    p.add_argument(
        "--from",
        dest="q_from",
        nargs="+",
        type=float,
        metavar="Q",
        help="start configuration (rad, or degrees with --deg)",
    )
    p.add_argument(
        "--to", dest="q_to", nargs="+", type=float, metavar="Q", help="goal configuration (rad, or degrees with --deg)"
    )
    p.add_argument("--deg", action="store_true", help="--from/--to are in degrees")
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="length of the --from/--to motion (s; default: the shortest the joint limits allow)",
    )
    p.add_argument(
        "--profile",
        choices=PROFILES,
        default="quintic",
        help="time profile of the --from/--to motion (default quintic)",
    )
    p.add_argument(
        "--rate", "--fps", dest="rate", type=float, default=30.0, metavar="HZ", help="frame rate (Hz, default 30)"
    )
    p.add_argument("--out", metavar="FILE.html", help="write a self-contained HTML page (no server needed)")
    p.add_argument("--png", metavar="FILE", help="also write a screenshot of the final pose")
    add_scene_argument(p, ": drawn in the page (also in --out); a motion that collides is reported on stderr")
    p.add_argument("--frames", action="store_true", help="draw the DH frames as axis triads")
    p.add_argument(
        "--decimate",
        type=float,
        default=None,
        metavar="F",
        help="keep the fraction F (0..1] of each STL/OBJ mesh's triangles: a lighter page",
    )
    p.add_argument("--port", type=int, default=None, help="web port of the live viewer")
    p.add_argument(
        "--exit-after",
        type=float,
        default=None,
        metavar="S",
        help="without --out: stop the live viewer after S seconds (default: Ctrl-C)",
    )
    add_params_argument(p)
    p.set_defaults(func=cmd_animate)


def _wait(seconds: float | None) -> None:
    if seconds is not None and seconds < 0:
        raise ValueError(f"--exit-after: must be >= 0 s, got {seconds}")
    try:
        if seconds is None:
            while True:
                time.sleep(3600)
        time.sleep(seconds)
    except KeyboardInterrupt:
        pass


def cmd_view(args: argparse.Namespace) -> int:
    arm = load_arm(args)
    q = joint_values(args.q, arm, args.deg) if args.q else arm.neutral()
    warn_outside_limits(arm, q)
    if args.exit_after is not None and args.exit_after < 0:
        raise ValueError(f"--exit-after: must be >= 0 s, got {args.exit_after}")
    if args.png:
        ensure_writable_file(args.png, "--png")
    scene = load_scene(args.scene)
    from ..viz import ArmViewer  # imported here: meshcat and its dependencies load slowly

    with ArmViewer(arm, q=q, port=args.port, frames=args.frames, scene=scene) as viewer:
        if viewer.contacts:
            pairs = ", ".join(sorted({str(c) for c in viewer.contacts}))
            print(f"warning: in collision: {pairs} (shown red)", file=sys.stderr)
        if args.png:
            print(f"wrote {viewer.save_png(args.png)}", file=sys.stderr)
        print(viewer.url, flush=True)
        _announce(args.exit_after)
        _wait(args.exit_after)
    return 0


def _announce(exit_after: float | None) -> None:
    until = "Ctrl-C stops it" if exit_after is None else f"stops in {exit_after:g} s (or on Ctrl-C)"
    print(f"meshcat viewer running on 127.0.0.1; {until}", file=sys.stderr, flush=True)


def cmd_animate(args: argparse.Namespace) -> int:
    arm = load_arm(args)
    out = ensure_writable_file(args.out, "--out") if args.out else None  # before any work
    if args.png:
        ensure_writable_file(args.png, "--png")
    if args.csv and (args.q_from or args.q_to):
        raise ValueError("give either a CSV file or --from/--to, not both")
    if args.csv:
        if args.duration is not None:
            raise ValueError("--duration: only for --from/--to (the CSV has its own times)")
        trajectory = read_csv(args.csv, arm.joint_names)
        check_motion_within_limits(arm, trajectory[1], field=args.csv)
        source = args.csv
    elif args.q_from is not None and args.q_to is not None:
        q_from = joint_values(args.q_from, arm, args.deg, field="--from")
        q_to = joint_values(args.q_to, arm, args.deg, field="--to")
        for name, q in (("--from", q_from), ("--to", q_to)):
            if not arm.within_limits(q):
                deg = np.round(np.degrees(q), 3).tolist()
                raise ValueError(f"{name}: {deg} deg is outside the joint limits")
        trajectory = plan_move(q_from, q_to, profile=args.profile, duration=args.duration, arm=arm)
        source = "--from/--to"
    else:
        raise ValueError("give a CSV file (t,joint1..joint5) or both --from and --to")
    scene = load_scene(args.scene)
    from ..viz import ArmViewer

    with ArmViewer(arm, port=args.port, frames=args.frames, scene=scene, decimate=args.decimate) as viewer:
        if viewer.checker is not None:
            report = viewer.checker.check_motion(trajectory if hasattr(trajectory, "sample") else trajectory[1])
            if report.success:
                print(f"collision check: {report}", file=sys.stderr)
            else:
                print(f"warning: the motion collides: {report.contact} at {report.time:.3f}", file=sys.stderr)
        duration = viewer.animate(trajectory, rate_hz=args.rate)
        print(f"animation of {source}: {duration:.3f} s at {args.rate:g} Hz", file=sys.stderr)
        if args.png:
            print(f"wrote {viewer.save_png(args.png)}", file=sys.stderr)
        if out is not None:
            print(f"wrote {viewer.save_html(out)}", flush=True)
            return 0
        print(viewer.url, flush=True)
        _announce(args.exit_after)
        _wait(args.exit_after)
    return 0
