"""Inverse kinematics: arm5_pin's DLS and closed form against a Pinocchio CLIK loop, rtb's ik_LM and ikpy.

Run: ``python benchmarks/bench_ik.py [--targets N] [--seed S] [--out FILE]``.

N targets (default 1,000) are made by forward kinematics of random configurations within the
joint limits, and every solver gets the same ones in the same run. Success is judged here, never
by a library's own flag: position error <= 1e-6 m, orientation error |log3(R* R^T)| <= 1e-6 rad,
and the answer within the joint limits. Times are per solve (median and 95th percentile of single
calls), restarts included; the batched closed form reports wall time / N of one call. Ratios are
to roboticstoolbox's C++ ``ETS.ik_LM`` measured in the same run.

Peers, all from the same fixed generic seed (not q = 0, which is singular):

* Pinocchio CLIK as in Pinocchio's inverse-kinematics example (log6 error, LOCAL Jacobian with
  Jlog6, damped pseudo-inverse with damp = 1e-12, ``pin.integrate``), with a full step (DT = 1)
  and stopping at |log6| < 1e-7 (their eps = 1e-4 is far looser than this benchmark's tolerance);
  no joint limits, as in the example;
* roboticstoolbox-python ``ETS.ik_LM`` (C++; ``robot.ets()`` cached, ``tol = 5e-13`` on
  0.5 e^T W e, ``slimit = 1`` so that the seed is the fixed one, joint limits on; the ratios are
  to this row), and once more with ``slimit = 100`` (its own random restarts);
* ikpy ``Chain.inverse_kinematics`` from the URDF (orientation mode "all").

The single-call solvers are timed side by side (``_common.time_alternated``: for each target every
solver once, in an order that rotates from target to target), so that the load of a shared
machine falls on every side alike; the times are CPU time per solve (``time.thread_time``), with
the wall clock beside them. Two more tables give the same targets in ``position`` mode
(with rtb's ``ik_LM`` on a position mask, slimit = 100, as the peer) and in ``position+axis``
mode (no peer has it): median, p95 and the slowest solve.
"""

from __future__ import annotations

import argparse
import math
import platform
import statistics
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
from _common import TOL_O, TOL_P, judge, time_alternated

from arm5_pin import Arm, _numba
from arm5_pin.ik import closed_form_solver, default_seed, solve_ik

warnings.filterwarnings("ignore")


def rtb_ets(arm: Arm):
    import roboticstoolbox as rtb

    links = [
        rtb.RevoluteDH(
            a=j.dh.a,
            alpha=j.dh.alpha,
            d=j.dh.d,
            offset=j.dh.theta_offset,
            qlim=[j.limits.lower, j.limits.upper],
        )
        for j in arm.params.joints
    ]
    return rtb.DHRobot(links).ets()


def ikpy_chain(arm: Arm):
    from ikpy.chain import Chain

    with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as f:
        f.write(arm.urdf)
    mask = [False] + [True] * arm.nq + [False]
    return Chain.from_urdf_file(f.name, base_elements=["base_link"], active_links_mask=mask)


def pinocchio_clik(arm: Arm, q0: np.ndarray) -> Callable[[np.ndarray], np.ndarray | None]:
    """The loop of Pinocchio's inverse-kinematics example, for the tool frame."""
    model = arm.model
    data = model.createData()
    fid = arm.frame_id("tool0")
    eps, it_max, dt, damp = 1e-7, 1000, 1.0, 1e-12

    def solve(T: np.ndarray) -> np.ndarray | None:
        oMdes = pin.SE3(T)
        q = q0.copy()
        for _ in range(it_max):
            pin.framesForwardKinematics(model, data, q)
            iMd = data.oMf[fid].actInv(oMdes)
            err = pin.log(iMd).vector
            if np.linalg.norm(err) < eps:
                return q
            J = pin.computeFrameJacobian(model, data, q, fid)  # LOCAL
            J = -np.dot(pin.Jlog6(iMd.inverse()), J)
            v = -J.T.dot(np.linalg.solve(J.dot(J.T) + damp * np.eye(6), err))
            q = pin.integrate(model, q, v * dt)
        return q

    return solve


def _judge_mode(arm: Arm, mode: str):  # noqa: ANN202 - a judge for time_alternated
    """(success, within, reached) of an answer in ``mode``: position (and the approach axis)."""

    def judged(q: np.ndarray | None, T: np.ndarray) -> tuple[bool, bool, bool]:
        if q is None or not np.all(np.isfinite(q)):
            return False, False, False
        within = bool(np.all((q >= arm.lower - 1e-9) & (q <= arm.upper + 1e-9)))
        Tq = arm.fk(np.asarray(q, dtype=float))
        reached = float(np.linalg.norm(Tq[:3, 3] - T[:3, 3])) <= TOL_P
        if mode == "position+axis":
            c = float(np.clip(Tq[:3, 2] @ T[:3, 2], -1.0, 1.0))
            reached &= math.acos(c) <= TOL_O
        return reached and within, within, reached

    return judged


def _table(rows: list[dict], ref: dict | None, ref100: dict | None) -> list[str]:
    lines = [
        "| solver | success | within limits | reached (limits ignored) | median per solve (us CPU) | p95 (us CPU) "
        "| max (us CPU) | median / p95 wall (us) | solves/s | median vs rtb ik_LM | p95 vs rtb slimit=100 |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        ratio = (
            f"{ref['median_us'] / r['median_us']:.2f}x faster"
            if ref and r["median_us"] <= ref["median_us"]
            else (f"{r['median_us'] / ref['median_us']:.2f}x slower" if ref else "-")
        )
        p95 = "-" if math.isnan(r["p95_us"]) else f"{r['p95_us']:.1f}"
        top = "-" if math.isnan(r.get("max_us", math.nan)) else f"{r['max_us']:.0f}"
        wall = f"{r['wall_median_us']:.0f} / {r['wall_p95_us']:.0f}" if "wall_median_us" in r else "-"
        p95_ratio = "-" if ref100 is None or math.isnan(r["p95_us"]) else f"{r['p95_us'] / ref100['p95_us']:.2f}x"
        lines.append(
            f"| {r['name']} | {100 * r['success']:.1f}% | {100 * r['within']:.1f}% | "
            f"{100 * r['reached']:.1f}% | "
            f"{r['median_us']:.2f} | {p95} | {top} | {wall} | {r['rate']:,.0f} | {ratio} | {p95_ratio} |"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", type=int, default=1000, help="number of FK-made targets (default 1000)")
    parser.add_argument("--seed", type=int, default=2026, help="seed of the random configurations")
    parser.add_argument("--out", default="out/bench/ik.md", help="markdown file to write")
    parser.add_argument("--skip-ikpy", action="store_true", help="leave ikpy out (it is slow)")
    args = parser.parse_args(argv)

    arm = Arm.default()
    Q = arm.random_configuration(args.targets, rng=args.seed)
    targets = arm.fk(Q)
    n = len(targets)
    q_seed = default_seed(arm)
    cf = closed_form_solver(arm)
    assert cf is not None
    print(f"solving {args.targets} targets ...", file=sys.stderr)

    def cf_single(T: np.ndarray) -> np.ndarray | None:
        s = cf.solve_pose(T, q0=q_seed)
        return s[0] if len(s) else None

    solvers: dict = {
        "arm5_pin solve_ik, DLS from the fixed seed": lambda T: solve_ik(arm, T, "pose", q_seed, closed_form=False).q,
        "arm5_pin solve_ik, seeded by the closed form": lambda T: solve_ik(arm, T, "pose", q_seed).q,
        "arm5_pin closed form, single call": cf_single,
        "Pinocchio CLIK example loop": pinocchio_clik(arm, q_seed),
    }
    try:
        ets = rtb_ets(arm)
    except Exception as exc:  # noqa: BLE001 - report any import failure
        print(f"  roboticstoolbox not available: {exc}", file=sys.stderr)
        ets = None
    if ets is not None:
        solvers["roboticstoolbox ETS.ik_LM (C++)"] = lambda T: (
            ets.ik_LM(T, q0=q_seed, ilimit=30, slimit=1, tol=5e-13, joint_limits=True).q
        )
        solvers["roboticstoolbox ETS.ik_LM (C++), slimit=100 (random restarts)"] = lambda T: (
            ets.ik_LM(T, q0=q_seed, ilimit=30, slimit=100, tol=5e-13, joint_limits=True).q
        )
    if not args.skip_ikpy:
        try:
            chain = ikpy_chain(arm)
        except Exception as exc:  # noqa: BLE001
            print(f"  ikpy not available: {exc}", file=sys.stderr)
            chain = None
        if chain is not None:
            init = np.concatenate(([0.0], q_seed, [0.0]))

            def ikpy_solve(T: np.ndarray) -> np.ndarray:
                sol = chain.inverse_kinematics(T[:3, 3], T[:3, :3], orientation_mode="all", initial_position=init)
                return np.asarray(sol[1:-1], dtype=float)

            solvers["ikpy inverse_kinematics"] = ikpy_solve
    rows = time_alternated(arm, solvers, targets)

    # batched closed form: one call for all targets
    qb, valid = cf.solve_pose_batch(targets, q0=q_seed)
    walls = []
    for _ in range(15):
        t = time.perf_counter()
        qb, valid = cf.solve_pose_batch(targets, q0=q_seed)
        walls.append(time.perf_counter() - t)
    wall = statistics.median(walls)
    judged = [judge(arm, qb[k, 0] if valid[k, 0] else None, targets[k]) for k in range(len(targets))]
    batch_row = {
        "name": f"arm5_pin closed form, batched ({n} per call)",
        "success": sum(j[0] for j in judged) / n,
        "within": sum(j[1] for j in judged) / n,
        "reached": sum(j[2] for j in judged) / n,
        "median_us": wall / n * 1e6,
        "p95_us": math.nan,
        "max_us": math.nan,
        "rate": n / wall,
    }
    big = np.tile(targets, (max(1, 100_000 // n), 1, 1))
    cf.solve_pose_batch(big, q0=q_seed)
    walls = []
    for _ in range(5):
        t = time.perf_counter()
        cf.solve_pose_batch(big, q0=q_seed)
        walls.append(time.perf_counter() - t)
    wall_big = statistics.median(walls)
    big_row = {**batch_row, "name": f"arm5_pin closed form, batched ({len(big)} per call)"}
    big_row.update(median_us=wall_big / len(big) * 1e6, rate=len(big) / wall_big)
    rows[3:3] = [batch_row, big_row]

    # the other modes: position (rtb's ik_LM with a position mask as the peer) and position+axis
    mode_rows: dict[str, list[dict]] = {}
    for mode in ("position", "position+axis"):
        peers: dict = {
            f"arm5_pin solve_ik, {mode}": lambda T, m=mode: solve_ik(arm, T[:3, 3] if m == "position" else T, m).q
        }
        if ets is not None and mode == "position":
            peers["roboticstoolbox ETS.ik_LM (C++), position mask, slimit=100"] = lambda T: (
                ets.ik_LM(T, q0=q_seed, ilimit=30, slimit=100, tol=5e-13, mask=[1, 1, 1, 0, 0, 0], joint_limits=True).q
            )
        mode_rows[mode] = time_alternated(arm, peers, targets, judged=_judge_mode(arm, mode))

    ref = next((r for r in rows if r["name"] == "roboticstoolbox ETS.ik_LM (C++)"), None)
    ref100 = next((r for r in rows if "slimit=100" in r["name"]), None)
    lines = [
        f"IK of {n} FK-made targets within the limits (pose mode; success = position <= 1e-6 m, "
        "orientation <= 1e-6 rad and within the limits, judged by this script); the single-call solvers "
        "timed side by side, target by target; times are the thread's CPU time per solve (the wall clock "
        "beside it; this machine is shared)",
        "",
        f"Python {platform.python_version()}, Pinocchio {pin.__version__}, numpy {np.__version__}, "
        f"kernels compiled (numba): {_numba.ENABLED}",
        "",
        *_table(rows, ref, ref100),
    ]
    for mode, mrows in mode_rows.items():
        peer = next((r for r in mrows if "slimit=100" in r["name"]), None)
        what = "position <= 1e-6 m" + (", approach axis <= 1e-6 rad" if mode == "position+axis" else "")
        lines += ["", f"The same targets in {mode} mode (success = {what}, within the limits):", ""]
        lines += _table(mrows, None, peer)
    text = "\n".join(lines) + "\n"
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
