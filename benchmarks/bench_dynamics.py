"""Dynamics speed and torque-limited timing: arm5_pin against raw Pinocchio, roboticstoolbox and toppra.

Run: ``make bench`` or ``python benchmarks/bench_dynamics.py [--batch N] [--paths K] [--out FILE]``.

Per call: median time of gravity torque, inverse dynamics (RNEA), mass matrix and forward
dynamics for one configuration of the paper's arm, arm5_pin and raw Pinocchio timed in alternation
(roboticstoolbox's ``gravload``, ``rne`` and ``inertia`` on the same DH table and inertials, when
installed). Batched: configurations per second over N configurations on one core (arm5_pin's
compiled gravity kernel, Pinocchio in a Python loop). Timing: K random spline paths through 5
waypoints with torque limits of 1.15 x the largest gravity torque along the path + 0.02 N m, the
same grid for both, timed by ``arm5_pin.dynamics.topp.time_path`` and by ``toppra`` (bench extra);
each answer checked at 1 kHz by inverse dynamics (the worst ratio of |value| to its limit over
velocity, acceleration and torque: <= 1 means no limit broken). Servo lines: the same K paths on
the arm with MG996R servos at 6 V and a 50 g payload, timed within the servos' torque-speed lines
by the constant bound at a speed cap (``line_passes=0``) and by the tangent passes on the line
(``line_passes=1, 2``), each answer checked at 1 kHz by ``check_torque`` (the line itself).

The raw Pinocchio side of the per-call table is the bare call: pin's bindings return a new array
(checked at the start of the run; were it a view into ``data``, the raw side would copy it out, as
a caller who keeps the result must). Everything in the same run: ratios are meaningful on a noisy
machine, absolute numbers are not.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time
import timeit
import tomllib
import warnings
from collections.abc import Callable
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).parent))
from _common import emit  # noqa: E402

from arm5_pin import Arm, ArmParams, _numba  # noqa: E402
from arm5_pin.description.urdf import link_inertial  # noqa: E402
from arm5_pin.dynamics.check import check_torque  # noqa: E402
from arm5_pin.dynamics.topp import JointPath, time_path  # noqa: E402

warnings.filterwarnings("ignore")


def paired_per_call_us(fns: dict[str, Callable[[], object]], number: int, repeat: int = 9) -> dict[str, float]:
    """Median time per call (us) of several functions timed in alternation."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for f in fns.values():
        f()
    for _ in range(repeat):
        for k, f in fns.items():
            times[k].append(timeit.timeit(f, number=number) / number * 1e6)
    return {k: statistics.median(v) for k, v in times.items()}


def wall_s(fn: Callable[[], object], repeat: int = 3) -> float:
    fn()
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def rtb_robot(arm: Arm):
    """The paper's DH table with the same link inertials in roboticstoolbox (its link frame i is DH frame i)."""
    try:
        import roboticstoolbox as rtb
    except Exception:  # noqa: BLE001 - not installed
        return None
    links = []
    for j in arm.params.joints:
        dh, inert = j.dh, link_inertial(j)
        c, s = math.cos(dh.alpha), math.sin(dh.alpha)
        Rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
        # our inertial is in link<i> (DH frame i-1 turned by theta); DH frame i = that * Tz(d) Tx(a) Rx(alpha)
        r = Rx.T @ (np.array(inert.com) - np.array([dh.a, 0.0, dh.d]))
        I = Rx.T @ inert.matrix @ Rx
        links.append(rtb.RevoluteDH(a=dh.a, alpha=dh.alpha, d=dh.d, offset=dh.theta_offset, m=inert.mass, r=r, I=I))
    robot = rtb.DHRobot(links)
    robot.gravity = [0.0, 0.0, -9.81]
    return robot


def toppra_time(arm: Arm, W: np.ndarray, ss: np.ndarray, trq: np.ndarray, grid: np.ndarray):
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    toppra.setup_logging("CRITICAL")
    model, data = arm.model, arm.data
    path = toppra.SplineInterpolator(ss, W)
    cons = [
        constraint.JointVelocityConstraint(arm.velocity_limit),
        constraint.JointAccelerationConstraint(arm.acceleration_limit),
        constraint.JointTorqueConstraint(
            lambda q, v, a: pin.rnea(model, data, q, v, a), np.vstack([-trq, trq]).T, np.zeros(arm.nq)
        ),
    ]
    return algo.TOPPRA(cons, path, gridpoints=grid, parametrizer="ParametrizeConstAccel").compute_trajectory()


def worst_ratio(arm: Arm, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, trq: np.ndarray) -> float:
    tau = np.array([pin.rnea(arm.model, arm.data, a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)])
    return float(
        max(
            (np.abs(qd) / arm.velocity_limit).max(),
            (np.abs(qdd) / arm.acceleration_limit).max(),
            (np.abs(tau) / trq).max(),
        )
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=1_000_000, help="configurations of the batched gravity (1,000,000)")
    ap.add_argument("--paths", type=int, default=8, help="random paths timed against toppra (8)")
    ap.add_argument("--grid", type=int, default=1000, help="grid segments of both timings (1000)")
    ap.add_argument("--out", type=Path, help="also write the tables to this file")
    args = ap.parse_args()
    arm = Arm.default()
    model, data = arm.model, arm.data
    rng = np.random.default_rng(0)
    q = arm.random_configuration(rng=rng)
    qd, qdd, tau = rng.normal(size=5), rng.normal(size=5), rng.normal(size=5)
    robot = rtb_robot(arm)
    lines = [
        "## Dynamics of the paper's arm (5 joints)",
        "",
        f"{platform.python_implementation()} {platform.python_version()}, pin {pin.__version__}, "
        f"numba {'on' if _numba.ENABLED else 'off'}, {os.cpu_count()} cores (batched runs use one)",
        "",
    ]
    if robot is not None:
        err = max(
            float(np.abs(robot.rne(q, qd, qdd) - arm.inverse_dynamics(q, qd, qdd)).max()),
            float(np.abs(robot.gravload(q) - arm.gravity_torque(q)).max()),
            float(np.abs(robot.inertia(q) - arm.mass_matrix(q)).max()),
        )
        lines += [f"roboticstoolbox on the same DH table and inertials: largest difference {err:.2e} N m", ""]
    lines += [
        "| per call | arm5_pin (us) | raw Pinocchio (us) | ratio | roboticstoolbox (us) |",
        "|---|---|---|---|---|",
    ]
    g1 = pin.computeGeneralizedGravity(model, data, q)
    kept = g1.copy()
    pin.computeGeneralizedGravity(model, data, q + 1.0)
    fresh = bool(g1.flags.owndata and np.array_equal(g1, kept))
    header = lines[-2:]
    lines[-2:] = [
        "raw Pinocchio returns a new array (the bare call is timed)"
        if fresh
        else "raw Pinocchio returns a view into data (timed with a copy out)",
        f"load average at the start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores",
        "",
        *header,
    ]
    out = (lambda f: f) if fresh else (lambda f: lambda: f().copy())
    cases = {
        "gravity torque": (
            lambda: arm.gravity_torque(q),
            lambda: pin.computeGeneralizedGravity(model, data, q),
            (lambda: robot.gravload(q)) if robot is not None else None,
        ),
        "inverse dynamics (RNEA)": (
            lambda: arm.inverse_dynamics(q, qd, qdd),
            lambda: pin.rnea(model, data, q, qd, qdd),
            (lambda: robot.rne(q, qd, qdd)) if robot is not None else None,
        ),
        "mass matrix (CRBA)": (
            lambda: arm.mass_matrix(q),
            lambda: pin.crba(model, data, q),
            (lambda: robot.inertia(q)) if robot is not None else None,
        ),
        "forward dynamics (ABA)": (
            lambda: arm.forward_dynamics(q, qd, tau),
            lambda: pin.aba(model, data, q, qd, tau),
            (lambda: robot.accel(q, qd, tau)) if robot is not None else None,
        ),
    }
    for name, (ours, raw, peer) in cases.items():
        t = paired_per_call_us({"ours": ours, "raw": out(raw)}, number=20000)
        p = f"{paired_per_call_us({'p': peer}, number=200, repeat=5)['p']:.1f}" if peer is not None else "not installed"
        lines.append(f"| {name} | {t['ours']:.2f} | {t['raw']:.2f} | {t['ours'] / t['raw']:.2f}x | {p} |")

    N = args.batch
    Q = arm.random_configuration(N, 1)
    small = Q[: min(N, 100_000)]
    lines += ["", f"| batched ({N:,} configurations, one core) | arm5_pin (per s) | raw Pinocchio loop (per s) |"]
    lines += ["|---|---|---|"]
    t_ours = wall_s(lambda: arm.gravity_torque(Q))
    t_raw = wall_s(lambda: [pin.computeGeneralizedGravity(model, data, x) for x in small], repeat=1)
    lines.append(f"| gravity torque | {N / t_ours:,.0f} | {len(small) / t_raw:,.0f} |")
    V, A = rng.normal(size=small.shape), rng.normal(size=small.shape)
    t_ours = wall_s(lambda: arm.inverse_dynamics(small, V, A), repeat=1)
    t_raw = wall_s(lambda: [pin.rnea(model, data, x, v, a) for x, v, a in zip(small, V, A, strict=True)], repeat=1)
    lines.append(f"| inverse dynamics ({len(small):,}) | {len(small) / t_ours:,.0f} | {len(small) / t_raw:,.0f} |")
    t_ours = wall_s(lambda: arm.mass_matrix(small), repeat=1)
    t_raw = wall_s(lambda: [pin.crba(model, data, x) for x in small], repeat=1)
    lines.append(f"| mass matrix ({len(small):,}) | {len(small) / t_ours:,.0f} | {len(small) / t_raw:,.0f} |")

    try:
        import toppra  # noqa: F401

        have_toppra = True
    except Exception:  # noqa: BLE001
        have_toppra = False
    lines += [
        "",
        f"## Torque-limited timing: {args.paths} random spline paths, {args.grid} grid segments (both)",
        "",
    ]
    if not have_toppra:
        lines.append("toppra is not installed (pip install -e '.[bench]'): arm5_pin alone")
    lines += [
        "| path | arm5_pin (s) | toppra (s) | ratio | arm5_pin ms | toppra ms | worst at 1 kHz: arm5_pin | toppra |",
        "|---|---|---|---|---|---|---|---|",
    ]
    grid = np.linspace(0.0, 1.0, args.grid + 1)
    ratios, t_mine, t_peer = [], [], []
    for k in range(args.paths):
        W = arm.random_configuration(5, 100 + k) * 0.5 + arm.neutral() * 0.5
        ss = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(W, axis=0), axis=1))])
        ss /= ss[-1]
        P = JointPath.spline(W, ss)
        trq = 1.15 * np.abs(arm.gravity_torque(P(np.linspace(0, 1, 400)))).max(axis=0) + 0.02
        time_path(arm, P, torque_limit=trq, grid_points=args.grid)  # warm
        t0 = time.perf_counter()
        mine = time_path(arm, P, torque_limit=trq, grid_points=args.grid)
        tm = time.perf_counter() - t0
        t = np.linspace(0.0, mine.duration, int(mine.duration * 1000) + 1)
        S = mine.sample(t)
        wm = worst_ratio(arm, S.q, S.qd, S.qdd, trq)
        if have_toppra:
            t0 = time.perf_counter()
            peer = toppra_time(arm, W, ss, trq, grid)
            tp = time.perf_counter() - t0
            tt = np.linspace(0.0, peer.duration, int(peer.duration * 1000) + 1)
            wp = worst_ratio(arm, peer(tt), peer(tt, 1), peer(tt, 2), trq)
            ratios.append(mine.duration / peer.duration)
            t_mine.append(tm)
            t_peer.append(tp)
            lines.append(
                f"| {k} | {mine.duration:.4f} | {peer.duration:.4f} | {mine.duration / peer.duration:.4f} | "
                f"{1e3 * tm:.1f} | {1e3 * tp:.1f} | {wm:.4f} | {wp:.3f} |"
            )
        else:
            lines.append(f"| {k} | {mine.duration:.4f} | - | - | {1e3 * tm:.1f} | - | {wm:.4f} | - |")
    if ratios:
        lines += [
            "",
            f"duration ratio arm5_pin / toppra: median {statistics.median(ratios):.4f}, "
            f"range {min(ratios):.4f} .. {max(ratios):.4f}; compute time median "
            f"{1e3 * statistics.median(t_mine):.1f} ms vs {1e3 * statistics.median(t_peer):.1f} ms",
        ]
    lines += servo_line_table(args.paths, args.grid)
    emit("\n".join(lines), args.out)
    return 0


def servo_arm() -> Arm:
    """The paper's arm with MG996R servos at 6 V on every joint and 50 g at the tool."""
    d = tomllib.loads(resources.files("arm5_pin").joinpath("data/arm5.toml").read_text("utf-8"))
    d["servos"] = {name: {"model": "MG996R", "voltage_v": 6.0} for name in Arm.default().joint_names}
    d["tool"] = {**d.get("tool", {}), "payload_kg": 0.05}
    return Arm(ArmParams.from_dict(d))


def servo_line_table(paths: int, grid: int) -> list[str]:
    """Timing within the servos' torque-speed lines: the constant bound against the tangent passes."""
    arm = servo_arm()
    passes = (0, 1, 2)
    lines = [
        "",
        f"## Timing within the servos' torque-speed lines: MG996R at 6 V, 50 g payload, {paths} paths, {grid} segments",
        "",
        "line_passes 0: constant torque at a speed cap (the first timing); 1, 2: tangent passes on the line. "
        "margin: the smallest torque left at 1 kHz by check_torque, as a share of stall (< 0: a break).",
        "",
        "| path | "
        + " | ".join(f"{p} passes (s)" for p in passes)
        + " | 2 / 0 | "
        + " | ".join(f"{p} ms" for p in passes)
        + " | margin 0 | margin 2 | breaks (2) |",
        "|---" * (2 * len(passes) + 5) + "|",
    ]
    gains, ms0, ms2, margins = [], [], [], []
    for k in range(paths):
        W = arm.random_configuration(5, 100 + k) * 0.5 + arm.neutral() * 0.5
        P = JointPath.spline(W)
        time_path(arm, P, grid_points=grid, line_passes=0)  # warm
        res, ms = {}, {}
        for p in passes:
            t0 = time.perf_counter()
            res[p] = time_path(arm, P, grid_points=grid, line_passes=p)
            ms[p] = 1e3 * (time.perf_counter() - t0)
        r0, r2 = check_torque(arm, res[0]), check_torque(arm, res[passes[-1]])
        breaks = int((r2.margins < 0).sum())
        d0, d2 = res[0].duration, res[passes[-1]].duration
        gains.append(d2 / d0)
        ms0.append(ms[0])
        ms2.append(ms[passes[-1]])
        margins.append(r2.margin)
        lines.append(
            f"| {k} | "
            + " | ".join(f"{res[p].duration:.4f}" for p in passes)
            + f" | {d2 / d0:.3f} | "
            + " | ".join(f"{ms[p]:.0f}" for p in passes)
            + f" | {r0.margin:.4f} | {r2.margin:.4f} | {breaks} |"
        )
    if gains:
        lines += [
            "",
            f"duration on the line / constant bound: median {statistics.median(gains):.3f}, range "
            f"{min(gains):.3f} .. {max(gains):.3f}; compute time median {statistics.median(ms2):.0f} ms vs "
            f"{statistics.median(ms0):.0f} ms; smallest margin at 1 kHz {min(margins):.4f} (>= 0: no break)",
        ]
    return lines


if __name__ == "__main__":
    sys.exit(main())
