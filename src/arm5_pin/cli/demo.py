"""``arm5 demo``: the main job, and the first thing a new user runs.

From the DH table to moving servos in one go: the URDF and its cross-validation, the paper's
Table 2 and Figure 4 reproduced, a pick and place of the paper's four cases planned collision free
in the paper's scene (IK, trajectories, limit checks, the table, the conveyor and the discharge
station), plots, a self-contained HTML animation with the scene, and the motion streamed to the
emulated board (``--port sim``, the default) or to a real arm (``--port /dev/ttyACM0``), checked
against the scene once more before the first setpoint is sent.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..description.urdf import urdf_from_params
from ..kinematics.crosscheck import cross_validate
from ..kinematics.model import Arm
from ._common import ensure_folder

if TYPE_CHECKING:
    from ..paper.pick_and_place import PickAndPlacePlan

STEPS = 8


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="the main job: paper reproduced, pick and place planned, previewed, streamed")
    p.add_argument("--out", default="out", help="output folder (default: out)")
    p.add_argument("--port", default="sim", help="serial port of the arm, or 'sim' for the emulated board (default)")
    p.add_argument("--no-stream", action="store_true", help="plan and preview only; send nothing")
    p.add_argument(
        "--cases",
        nargs="+",
        type=int,
        default=[1, 2, 3, 4],
        metavar="K",
        help="which of the paper's four cases to pick and place (default: all)",
    )
    p.add_argument("--rate", type=float, default=50.0, help="streaming rate (Hz, default 50)")
    p.add_argument(
        "--scene",
        default="paper",
        metavar="FILE",
        help="the obstacles: a scene TOML file, 'paper' (default: the paper's table, conveyor and "
        "discharge station) or 'none'",
    )
    p.set_defaults(func=cmd_demo)


class _Steps:
    """Numbered progress lines with the time each step took."""

    def __init__(self, total: int) -> None:
        self.total, self.k, self.t = total, 0, time.perf_counter()

    def start(self, what: str) -> None:
        self.k += 1
        self.t = time.perf_counter()
        print(f"[{self.k}/{self.total}] {what} ...", flush=True)

    def done(self, what: str) -> None:
        print(f"      {what} ({time.perf_counter() - self.t:.1f} s)", flush=True)


def _progress_bar(label: str):
    """A progress callback ``(done, total)`` that redraws one line (or prints every 10 %)."""
    tty = sys.stdout.isatty()
    last = [-1]

    def update(done: int, total: int) -> None:
        pct = int(100 * done / max(total, 1))
        if tty:
            bar = "#" * (pct // 4)
            print(f"\r      {label} [{bar:<25}] {pct:3d}% ({done}/{total})", end="", flush=True)
            if done >= total:
                print()
        elif pct // 10 != last[0]:
            last[0] = pct // 10
            print(f"      {label}: {pct}% ({done}/{total})", flush=True)

    return update


@dataclass
class _Run:
    """What the steps of one demo share: the arguments, the arm, the output folder, the results."""

    args: argparse.Namespace
    arm: Arm
    out: Path
    steps: _Steps
    files: list[Path] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    scene: object = None


def cmd_demo(args: argparse.Namespace) -> int:
    _check_arguments(args)
    run = _start(args)
    _model(run)
    _table2(run)
    _figure4(run)
    plan = _pick_and_place(run)
    _workspace(run)
    _preview(run, plan)
    if not args.no_stream:
        _stream(run, plan)
    return _summary(run)


def _check_arguments(args: argparse.Namespace) -> None:
    """Refuse bad arguments before anything is computed or written."""
    if not args.cases or any(c not in (1, 2, 3, 4) for c in args.cases):
        raise ValueError(f"cases: expected case numbers among 1, 2, 3, 4, got {args.cases}")
    if not 1.0 <= args.rate <= 1000.0:
        raise ValueError(f"--rate: must be 1..1000 Hz, got {args.rate:g}")


def _start(args: argparse.Namespace) -> _Run:
    from .collision import load_scene

    scene = None if args.scene == "none" else load_scene(args.scene)
    out = ensure_folder(args.out, "--out")
    return _Run(args, Arm.default(), out, _Steps(STEPS if not args.no_stream else STEPS - 1), scene=scene)


def _model(run: _Run) -> None:
    """1. The URDF from the DH table, and Pinocchio cross-validated against the paper's equations."""
    run.steps.start("URDF from the DH table, cross-validated against the paper's equations")
    urdf_path = run.out / "arm5.urdf"
    urdf_path.write_text(urdf_from_params(run.arm.params), encoding="utf-8")
    run.files.append(urdf_path)
    report = cross_validate(run.arm, samples=1000)
    worst = max(report.comparisons, key=lambda c: c.error / c.tolerance)
    if not report.success:
        run.failures.append("cross-validation")
    run.steps.done(
        f"{len(report.comparisons)} comparisons over {report.samples} configurations: "
        f"{'all within 1e-9' if report.success else 'SOME FAILED'}; largest {worst.error:.1e} {worst.unit} "
        f"({worst.name})"
    )


def _table2(run: _Run) -> None:
    """2. The four cases' joint angles recovered from Table 2, and the units settled."""
    from .. import paper

    run.steps.start("Table 2: recovering the four cases' joint angles from the printed velocities")
    t2 = paper.table2(starts=16)
    print(
        f"      case | {'printed v (10^3 mm/s)':23} | {'recovered theta1..theta5 (deg)':39} "
        f"| correct v at 20 deg/s (m/s)"
    )
    for rec, vel in zip(t2.recoveries, t2.velocities, strict=True):
        print(
            f"      {rec.case:4d} | {_fmt(rec.printed[:3], 7, 3)} | {_fmt(np.degrees(rec.best.q), 7, 2)} "
            f"| {_fmt(vel.linear, 7, 4)}"
        )
    fitting = [i.interpretation.key for i in t2.interpretations if i.fits]
    fits = all(r.best.fits for r in t2.recoveries)
    if not fits:
        run.failures.append("Table 2")
    run.steps.done(
        f"every printed digit reproduced: {fits}; the numbers fit "
        f"only '{', '.join(fitting)}' (the rate 20 used as if in rad/s: linear values 57.3x too large)"
    )


def _figure4(run: _Run) -> None:
    """3. Figure 4: the cubic's acceleration jumps measured, the quintic without them."""
    from ..paper.figure4 import figure4, plot_figure4

    run.steps.start("Figure 4: cubic and quintic trajectories of the four cases")
    f4 = figure4()
    run.files += plot_figure4(f4, run.out / "figure4")
    jumps = np.degrees(np.max([np.abs(c.cubic_metrics.start_acceleration_jump).max() for c in f4]))
    qjumps = np.degrees(np.max([np.abs(c.quintic_metrics.max_acceleration_jump).max() for c in f4]))
    run.steps.done(f"cubic acceleration jumps up to {jumps:.2f} deg/s^2 (= 6 dq/tf^2); quintic: {qjumps:.1e}")


def _pick_and_place(run: _Run) -> PickAndPlacePlan:
    """4. The pick and place of the chosen cases, checked against every limit; its CSV and plot."""
    from ..paper.pick_and_place import plan_pick_and_place
    from ..trajectory import plot_trajectory

    arm, cases = run.arm, run.args.cases
    where = f" in the scene ({', '.join(o.name for o in run.scene)})" if run.scene is not None else ""
    run.steps.start(f"pick and place of cases {', '.join(map(str, cases))}{where}: IK along the paths, S-curves")
    plan = plan_pick_and_place(arm, cases=cases, progress=lambda m: print(f"      {m}", flush=True), scene=run.scene)
    csv_path = plan.trajectory.to_csv(run.out / "pick_and_place.csv", run.args.rate)
    plot_path = run.out / "pick_and_place.png"
    plot_trajectory(plan.trajectory, plot_path, deg=True, title="Pick and place of the paper's four cases")
    run.files += [Path(csv_path), plot_path]
    m = plan.metrics
    print(
        f"      {len(plan.segments)} segments, {plan.duration:.2f} s; peak joint speed "
        f"{m.peak_velocity.max():.2f} rad/s (limit {arm.velocity_limit.min():.1f}), peak acceleration "
        f"{m.peak_acceleration.max():.1f} rad/s^2 (limit {arm.acceleration_limit.min():.1f})"
    )
    if plan.collision is not None:
        c = plan.collision
        moves = f"{len(plan.planned)} joint moves by plan_path ({_counts(plan.planned)})"
        verdict = "collision free" if c.success else f"COLLISION {c.contact} at t = {c.time:.3f} s"
        print(
            f"      {moves}; independent continuous check (coal): {verdict}, clearance along the motion "
            f">= {c.min_clearance * 1e3:.1f} mm ({c.checks} distance queries)"
        )
        if not c.success:
            run.failures.append("pick and place collision")
    if not (plan.within_limits and plan.within_speeds):
        run.failures.append("pick and place limits")
    run.steps.done(
        f"within the joint range: {plan.within_limits}; within speed and acceleration limits: {plan.within_speeds}"
    )
    return plan


def _workspace(run: _Run) -> None:
    """5. The reachable workspace within the joint limits, coloured by manipulability."""
    from ..kinematics.workspace import plot_workspace, sample_workspace

    run.steps.start("workspace within the joint limits, coloured by manipulability")
    ws = sample_workspace(run.arm, samples=100_000, seed=0)
    run.files += plot_workspace(ws, run.out)
    z = ws.points[:, 2]
    run.steps.done(f"reach {ws.reach:.3f} m, z from {z.min():.3f} to {z.max():.3f} m")


def _preview(run: _Run, plan: PickAndPlacePlan) -> None:
    """6. A self-contained HTML animation of the pick and place, and a screenshot."""
    from ..viz import ArmViewer

    run.steps.start("preview: self-contained HTML animation and a screenshot (meshcat, headless chromium)")
    with ArmViewer(run.arm, scene=run.scene) as viewer:
        for T in plan.picks:
            viewer.set_target(T[:3, 3], approach=T[:3, 2])
        viewer.animate(plan.trajectory, rate_hz=30)
        html = viewer.save_html(run.out / "pick_and_place.html")
        viewer.show(np.asarray(plan.trajectory.sample(np.array([plan.segments[1].start + 0.8])).q[0]))
        png = viewer.save_png(run.out / "arm.png")
    run.files += [html, png]
    run.steps.done(f"open {html} in any browser (no server needed)")


def _stream(run: _Run, plan: PickAndPlacePlan) -> None:
    """7. The motion streamed to the board, checked with the board's own counters."""
    from ..hardware.bridge import ServoBridge
    from ..hardware.driver import ServoDriver

    port, rate = run.args.port, run.args.rate
    run.steps.start(f"streaming the motion to {'the emulated board' if port == 'sim' else port} at {rate:g} Hz")
    checker = None
    if run.scene is not None:
        from ..collision import CollisionChecker

        checker = CollisionChecker(run.arm, run.scene)
    driver: ServoDriver
    with ServoBridge(port, run.arm) as driver:
        driver.enable()
        driver.move_to(plan.trajectory.q_start, duration=0.0, checker=checker)
        result = driver.stream(plan.trajectory, rate_hz=rate, progress=_progress_bar("setpoints"), checker=checker)
        state = driver.joint_state()
        driver.disable()
    board = state.detail  # the board's own counters (STATUS)
    if board["stream_setpoints"] != result.setpoints or board["stream_gaps"]:
        run.failures.append("stream")
    run.steps.done(
        f"{result.setpoints} setpoints acknowledged at {result.rate_hz:.1f} Hz, board counted "
        f"{board['stream_setpoints']} applied, {board['stream_gaps']} missing, {board['duplicates']} duplicates; "
        f"final pulses {', '.join(f'{p:.0f}' for p in board['pulse_us'])} us"
    )


def _summary(run: _Run) -> int:
    """8. The files written, and the exit code: 1 if any check failed."""
    run.steps.start("summary")
    for f in run.files:
        print(f"      {f}")
    if run.failures:
        print(f"      FAILED: {', '.join(run.failures)}")
        return 1
    run.steps.done("everything checked; files above")
    return 0


def _counts(names: list[str]) -> str:
    """``["straight", "straight", "rrtconnect"]`` -> ``"2 straight, 1 rrtconnect"``."""
    seen: dict[str, int] = {}
    for n in names:
        seen[n] = seen.get(n, 0) + 1
    return ", ".join(f"{k} {n}" for n, k in seen.items())


def _fmt(v: np.ndarray, width: int, precision: int) -> str:
    return " ".join(f"{x + 0.0:{width}.{precision}f}" for x in v)
