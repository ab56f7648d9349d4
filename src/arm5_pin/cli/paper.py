"""``arm5 paper equations|table2|figure4|conclusions|workspace``: the paper, reproduced."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .. import paper
from ..kinematics.workspace import plot_workspace, sample_workspace
from ..paper.figure4 import DURATION, HOME_DEG, figure4, plot_figure4
from ._common import add_params_argument, ensure_folder, load_arm, print_json, to_jsonable, write_text

#: Largest accepted difference between Pinocchio and the paper's closed forms (m, 1).
EQUATIONS_TOLERANCE = 1e-12


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("paper", help="the paper reproduced: equations, Table 2, conclusions, workspace")
    psub = p.add_subparsers(dest="paper_command", metavar="WHAT")
    psub.required = True

    def common(q: argparse.ArgumentParser) -> None:
        q.add_argument("--out", metavar="DIR", help="also write the results (JSON, plots) into DIR")
        q.add_argument("--json", action="store_true", help="print JSON")
        q.add_argument("--seed", type=int, default=0, help="random seed (default 0)")

    q = psub.add_parser("equations", help="Table 1's arm in Pinocchio vs the paper's m11..m34 and J11..J15")
    q.add_argument("--samples", type=int, default=2000, help="random configurations (default 2000)")
    common(q)
    q.set_defaults(func=cmd_equations)

    q = psub.add_parser("table2", help="recover the four cases from Table 2 and settle its units")
    q.add_argument("--starts", type=int, default=32, help="least-squares starts per case (default 32)")
    common(q)
    q.set_defaults(func=cmd_table2)

    q = psub.add_parser("figure4", help="Figure 4: cubic (and quintic) trajectories of the four cases")
    q.add_argument("--duration", type=float, default=DURATION, help=f"duration of each move (s, default {DURATION:g})")
    common(q)
    q.set_defaults(func=cmd_figure4)

    q = psub.add_parser("conclusions", help="the paper's conclusions checked one by one")
    q.add_argument("--samples", type=int, default=500, help="random configurations (default 500)")
    common(q)
    q.set_defaults(func=cmd_conclusions)

    q = psub.add_parser("workspace", help="reachable workspace within the limits, with manipulability")
    q.add_argument("--samples", type=int, default=200_000, help="configurations (default 200000)")
    q.add_argument("--voxel", type=float, default=0.01, help="voxel edge of the 3-D volume estimate (m)")
    q.add_argument("--cell", type=float, default=0.005, help="cell edge of the cross-section estimate (m)")
    common(q)
    add_params_argument(q)
    q.set_defaults(func=cmd_workspace)


def _positive(value: int, name: str) -> int:
    if value < 1:
        raise ValueError(f"{name}: must be at least 1, got {value}")
    return value


def _check_out(args: argparse.Namespace) -> None:
    """``--out DIR`` created and checked for writing before anything is computed."""
    if args.out:
        ensure_folder(args.out, "--out")


def _write_json(args: argparse.Namespace, name: str, obj: Any) -> Path | None:
    if not args.out:
        return None
    path = write_text(Path(args.out) / f"paper_{name}.json", json.dumps(to_jsonable(obj), indent=2) + "\n", "--out")
    print(f"wrote {path}", file=sys.stderr)
    return path


def _fmt(row: np.ndarray, width: int = 7, precision: int = 3) -> str:
    return " ".join(f"{x:{width}.{precision}f}" for x in row)


# -- equations ---------------------------------------------------------------------------------


def cmd_equations(args: argparse.Namespace) -> int:
    samples = _positive(args.samples, "--samples")
    _check_out(args)
    entries = paper.equations(samples=samples, seed=args.seed)
    ok = all(e.error <= EQUATIONS_TOLERANCE for e in entries)
    result = {
        "samples": samples,
        "seed": args.seed,
        "tolerance": EQUATIONS_TOLERANCE,
        "ok": ok,
        "table1_mm_deg": [
            dict(zip(("link", "a_mm", "alpha_deg", "d_mm"), r, strict=True)) for r in paper.TABLE1_MM_DEG
        ],
        "entries": [e.as_dict() for e in entries],
    }
    _write_json(args, "equations", result)
    if args.json:
        print_json(result)
        return 0 if ok else 1
    print("Table 1 (as printed)            link   a_i [mm]  alpha_i [deg]  d_i [mm]")
    for link, a, alpha, d in paper.TABLE1_MM_DEG:
        print(f"{'':32}{link:4d} {a:10.0f} {alpha:14.0f} {d:9.0f}")
    print(
        f"\nPinocchio (URDF from Table 1) vs the paper's closed forms, largest |difference| over "
        f"{samples} random configurations:"
    )
    width = max(len(e.name) for e in entries)
    for e in entries:
        status = "ok" if e.error <= EQUATIONS_TOLERANCE else "FAIL"
        print(f"  {e.name:<{width}}  {e.error:9.2e} {e.unit:<6} {status}")
    print(f"all entries agree within {EQUATIONS_TOLERANCE:.0e}" if ok else "SOME ENTRIES DIFFER")
    return 0 if ok else 1


# -- table 2 -----------------------------------------------------------------------------------


def cmd_table2(args: argparse.Namespace) -> int:
    starts = _positive(args.starts, "--starts")
    _check_out(args)
    print(f"fitting theta1..theta4 to Table 2 ({starts} starts per case, 3 interpretations) ...", file=sys.stderr)
    report = paper.table2(starts=starts, seed=args.seed)
    result = report.as_dict()
    _write_json(args, "table2", result)
    if args.json:
        print_json(result)
        return 0 if _fits(report) else 1

    cols = "".join(f"{c:>8}" for c in paper.TABLE2_COLUMNS)
    print("Table 2 as printed (v in 10^3 mm/s, w in 10^3 deg/s; joint rate 20 deg/s, theta5 = 90 deg)")
    print(f"  case{cols}   | recovered theta1..theta5 [deg]")
    for r in report.recoveries:
        print(f"  {r.case:4d} {_fmt(r.printed)}  | {_fmt(np.degrees(r.best.q), 8, 3)}")
    print(
        f"\nreproduced from the recovered angles (interpretation 'rate_number'), "
        f"|residual| / {paper.PRINT_PRECISION} (<= 1: within the printing precision)"
    )
    print(f"  case{cols}   fits  in limits")
    for r in report.recoveries:
        b = r.best
        print(
            f"  {r.case:4d} {_fmt(b.residual_ratio)}   {'yes' if b.fits else 'NO':>4}  "
            f"{'yes' if b.within_limits else 'no'}"
        )
    print("\nevery local solution found (branches), best first:")
    for r in report.recoveries:
        for k, b in enumerate(r.branches):
            print(
                f"  case {r.case} branch {k + 1}: theta [deg] = {_fmt(np.degrees(b.q[:4]), 8, 2)}   "
                f"max |res|/prec = {np.max(b.residual_ratio):8.2f}   "
                f"{'within limits' if b.within_limits else 'outside limits'}"
            )
    print(
        "\nunits: which computation reproduces the printed numbers "
        "(largest |residual| / precision per case, best branch)"
    )
    for i in report.interpretations:
        mark = "FITS" if i.fits else "no"
        key, text = i.interpretation.key, i.interpretation.description
        print(f"  {key:<12} {_fmt(i.max_ratio, 9, 2)}  {mark:>4}  {text}")
    print(
        "  common joint rate fitted with the angles (per case): "
        + ", ".join(f"{x:.3f}" for x in report.rates)
        + "  (the number 20)"
    )
    print("\nwhat the printed values are, and the physically correct velocities (Pinocchio):")
    print("  case   v if 20 were rad/s [m/s]    | correct v at 20 deg/s [m/s] | correct w [deg/s]")
    for v in report.velocities:
        print(
            f"  {v.case:4d}  {_fmt(v.linear_if_not_converted, 7, 3)}  | {_fmt(v.linear, 8, 4)} "
            f"| {_fmt(v.angular_deg_s, 7, 2)}"
        )
    print(
        "  -> linear: printed x 10^3 mm/s equals the velocity at 20 rad/s per joint, 180/pi = 57.3 times\n"
        "     the velocity at 20 deg/s; angular: printed x 10^3 deg/s is the correct angular velocity\n"
        "     at 20 deg/s."
    )
    return 0 if _fits(report) else 1


def _fits(report: paper.Table2Report) -> bool:
    return all(r.best.fits for r in report.recoveries)


# -- conclusions -------------------------------------------------------------------------------


def cmd_conclusions(args: argparse.Namespace) -> int:
    samples = _positive(args.samples, "--samples")
    _check_out(args)
    claims = paper.conclusions(samples=samples, seed=args.seed)
    ok = all(c.holds for c in claims if not c.note)
    result = {"samples": samples, "seed": args.seed, "all_hold": ok, "claims": [c.as_dict() for c in claims]}
    _write_json(args, "conclusions", result)
    if args.json:
        print_json(result)
        return 0 if ok else 1
    for k, c in enumerate(claims, 1):
        status = "note " if c.note else ("holds" if c.holds else "FAILS")
        print(f"[{status}] {k}. {c.claim}")
        print(f"         {c.detail}")
        print(f"         checked by: {c.check}")
    print("every claim holds" if ok else "SOME CLAIMS DO NOT HOLD")
    return 0 if ok else 1


# -- figure 4 ----------------------------------------------------------------------------------


def cmd_figure4(args: argparse.Namespace) -> int:
    if not args.duration > 0:
        raise ValueError(f"--duration: must be > 0 s, got {args.duration}")
    _check_out(args)
    cases = figure4(duration=args.duration)
    rows = []
    for c in cases:
        for j in range(5):
            rows.append(
                {
                    "case": c.case,
                    "joint": j + 1,
                    "delta_deg": float(np.degrees(c.qf[j] - c.q0[j])) + 0.0,
                    "cubic_start_jump_deg_s2": float(np.degrees(c.cubic_metrics.start_acceleration_jump[j])),
                    "expected_6dq_over_tf2_deg_s2": float(np.degrees(c.expected_cubic_jump[j])),
                    "cubic_end_jump_deg_s2": float(np.degrees(c.cubic_metrics.end_acceleration_jump[j])) + 0.0,
                    "quintic_max_jump_deg_s2": float(np.degrees(c.quintic_metrics.max_acceleration_jump[j])),
                    "cubic_peak_velocity_deg_s": float(np.degrees(c.cubic_metrics.peak_velocity[j])),
                    "quintic_peak_velocity_deg_s": float(np.degrees(c.quintic_metrics.peak_velocity[j])),
                }
            )
    result = {"duration_s": args.duration, "home_deg": list(HOME_DEG), "rows": rows}
    if args.out:
        result["plots"] = [str(p) for p in plot_figure4(cases, args.out)]
    _write_json(args, "figure4", result)
    if args.json:
        print_json(result)
        return 0
    print(f"Figure 4: moves from {HOME_DEG} deg to each case in {args.duration:g} s; acceleration jumps in deg/s^2")
    print(
        f"{'case':>4} {'joint':>5} {'dq (deg)':>9} {'cubic jump at 0':>16} {'6 dq/tf^2':>10} "
        f"{'cubic jump at tf':>17} {'quintic max jump':>17} {'peak v cubic/quintic (deg/s)':>30}"
    )
    for r in rows:
        print(
            f"{r['case']:>4} {r['joint']:>5} {r['delta_deg']:9.3f} {r['cubic_start_jump_deg_s2']:16.4f} "
            f"{r['expected_6dq_over_tf2_deg_s2']:10.4f} {r['cubic_end_jump_deg_s2']:17.4f} "
            f"{r['quintic_max_jump_deg_s2']:17.2e} {r['cubic_peak_velocity_deg_s']:14.3f} / "
            f"{r['quintic_peak_velocity_deg_s']:.3f}"
        )
    for path in result.get("plots", []):
        print(f"wrote {path}")
    return 0


# -- workspace ---------------------------------------------------------------------------------


def cmd_workspace(args: argparse.Namespace) -> int:
    samples = _positive(args.samples, "--samples")
    arm = load_arm(args)
    _check_out(args)
    print(f"sampling {samples} configurations within the limits ...", file=sys.stderr)
    ws = sample_workspace(arm, samples=samples, seed=args.seed, voxel=args.voxel, cell=args.cell)
    summary = ws.summary()
    if args.out:
        paths = plot_workspace(ws, args.out)
        summary["plots"] = [str(p) for p in paths]
        for path in paths:
            print(f"wrote {path}", file=sys.stderr)
    _write_json(args, "workspace", summary)
    if args.json:
        print_json(summary)
        return 0
    z0, z1 = ws.z_range
    rev = ws.revolution_volume
    print(f"reachable workspace of {arm.params.name} ({ws.samples} configurations within the limits, {ws.route})")
    print(f"  reach (largest |p|)          {ws.reach:.4f} m   (bound: sum of link lengths {ws.reach_bound:.4f} m)")
    print(f"  largest horizontal radius    {ws.radius:.4f} m")
    print(f"  z range                      {z0:.4f} .. {z1:.4f} m")
    if rev is not None:
        print(f"  volume (solid of revolution) {rev:.4f} m^3  ({ws.cell * 1e3:g} mm cells in joint 1's plane)")
    print(
        f"  volume (occupied voxels)     {ws.voxel_volume:.4f} m^3  "
        f"({ws.voxels} voxels of {ws.voxel * 1e3:g} mm; needs more samples to converge)"
    )
    print(
        f"  translational manipulability max {ws.max_manipulability * 1e3:.3f} x 10^-3 m^3 at q = "
        f"({', '.join(f'{x:.1f}' for x in np.degrees(ws.q_at_max))}) deg, median "
        f"{summary['median_manipulability_m3'] * 1e3:.3f} x 10^-3 m^3"
    )
    if not args.out:
        print("  (plots: add --out DIR)")
    return 0
