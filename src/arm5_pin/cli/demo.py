"""``arm5 demo``: the first thing a new user runs."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..crosscheck import cross_validate
from ..model import Arm
from ..urdf import urdf_from_params


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the demo: URDF, cross-validation, ...")
    p.add_argument("--out", default="out", help="output folder (default: out)")
    p.add_argument("--port", default="sim", help="serial port of the arm, or 'sim' (default)")
    p.set_defaults(func=cmd_demo)


def cmd_demo(args: argparse.Namespace) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    arm = Arm.default()
    urdf_path = out / "arm5.urdf"
    urdf_path.write_text(urdf_from_params(arm.params), encoding="utf-8")
    print(f"[1/2] wrote the URDF generated from the DH table: {urdf_path}")
    report = cross_validate(arm, samples=2000)
    print(f"[2/2] cross-validation over {report.samples} configurations:")
    for c in report.comparisons:
        print(f"      {'ok  ' if c.ok else 'FAIL'} {c.error:8.1e} {c.unit:<15} {c.name}")
    return 0 if report.ok else 1
