"""The library's hot paths on two git revisions, alternating: a before/after check of a change.

Run: ``python benchmarks/compare_revisions.py OLD [NEW] [--rounds R] [--calls N]``.

Each revision's ``src/`` is taken with ``git archive`` into a temporary folder (NEW defaults to
the working tree) and imported first by ``PYTHONPATH``, in a fresh process per round; the sides
alternate round by round, with the order flipped every round, so that a shared machine's load
falls on both alike. A process times, on the paper's arm (``Arm.default()``): the cold start (the
import and the first arm, wall clock), ``solve_ik`` in its three modes, the closed form, a
synchronised S-curve move, an exact collision check and the gravity torque and mass matrix, each
as the median CPU time (``time.thread_time``) of N calls on random configurations. The table
gives the mean over the rounds per side and the ratio new / old. Both sides run in this
interpreter's environment, so only the package's own code differs.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def child(calls: int) -> dict[str, float]:
    """This process's timings (us, and ms for the cold start) of whatever arm5_pin is importable."""
    t_start = time.perf_counter()
    import numpy as np

    from arm5_pin import Arm
    from arm5_pin.collision import CollisionChecker, Scene
    from arm5_pin.ik import closed_form_solver, default_seed, solve_ik
    from arm5_pin.trajectory import MovePlanner, plan_move

    arm = Arm.default()
    out = {"cold: import + Arm.default() (ms)": (time.perf_counter() - t_start) * 1e3}

    def median_us(fn, args) -> float:
        times = []
        for a in args:
            t = time.thread_time()
            fn(a)
            times.append(time.thread_time() - t)
        return statistics.median(times) * 1e6

    Q = arm.random_configuration(calls, 7)
    poses = [arm.fk(q) for q in Q]
    points = [T[:3, 3].copy() for T in poses]
    axes = [T[:3, 2].copy() for T in poses]
    seed = default_seed(arm)
    closed = closed_form_solver(arm)
    for T in poses[:5]:  # warm up (compiled kernels, caches)
        solve_ik(arm, T, q0=seed, closed_form=False), solve_ik(arm, T)
    out["solve_ik pose, DLS fixed seed (us)"] = median_us(lambda T: solve_ik(arm, T, q0=seed, closed_form=False), poses)
    out["solve_ik pose, closed-form seeded (us)"] = median_us(lambda T: solve_ik(arm, T), poses)
    out["closed form, one pose (us)"] = median_us(closed.solve_pose, poses)
    out["solve_ik position (us)"] = median_us(lambda p: solve_ik(arm, p, "position"), points)
    out["solve_ik position+axis (us)"] = median_us(
        lambda k: solve_ik(arm, points[k], "position+axis", approach=axes[k]), range(calls)
    )
    pairs = list(zip(Q[:-1], Q[1:], strict=True))
    planner = MovePlanner(arm)
    out["MovePlanner.plan, S-curve (us)"] = median_us(lambda p: planner.plan(p[0], p[1]), pairs)
    out["plan_move(arm=) (us)"] = median_us(lambda p: plan_move(p[0], p[1], arm=arm), pairs)
    scene = Scene()
    scene.add_box("table", (0.6, 0.6, 0.02), (0.0, 0.0, -0.011))
    scene.add_box("block", (0.05, 0.05, 0.05), (0.2, 0.1, 0.2))
    checker = CollisionChecker(arm, scene)
    for q in Q[:20]:
        checker.in_collision(q), arm.gravity_torque(q)
    out["CollisionChecker.in_collision, exact (us)"] = median_us(checker.in_collision, Q)
    out["Arm.gravity_torque (us)"] = median_us(arm.gravity_torque, Q)
    out["Arm.mass_matrix (us)"] = median_us(arm.mass_matrix, Q)
    assert np.isfinite(list(out.values())).all()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", nargs="?", help="the revision before the change (a commit, branch or tag)")
    ap.add_argument("new", nargs="?", help="the revision after it (default: the working tree)")
    ap.add_argument("--rounds", type=int, default=6, help="processes per side (default 6)")
    ap.add_argument("--calls", type=int, default=300, help="calls per hot path and process (default 300)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.calls)))
        return 0
    # here, not at the top: a child process times the package's import itself
    from _common import ROOT, export_revision

    if args.old is None:
        ap.error("the revision before the change is required")
    if args.rounds < 1 or args.calls < 10:
        ap.error("--rounds must be >= 1 and --calls >= 10")
    with tempfile.TemporaryDirectory() as tmp:
        old_src = export_revision(args.old, Path(tmp) / "old")
        new_src = export_revision(args.new, Path(tmp) / "new") if args.new else ROOT / "src"
        sides = {"old": old_src, "new": new_src}
        results: dict[str, list[dict[str, float]]] = {"old": [], "new": []}
        for r in range(args.rounds):
            for name in ("old", "new") if r % 2 == 0 else ("new", "old"):
                env = dict(os.environ, PYTHONPATH=str(sides[name]))
                cmd = [sys.executable, __file__, "--child", "--calls", str(args.calls)]
                done = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tmp)
                if done.returncode:
                    print(done.stderr, file=sys.stderr)
                    return 1
                results[name].append(json.loads(done.stdout.splitlines()[-1]))
                print(f"  round {r + 1}, {name}", file=sys.stderr)
    new_label = args.new or "working tree"
    print(
        f"*{args.old} (old) against {new_label} (new): {args.rounds} processes per side, alternating; "
        f"median of {args.calls} calls per process, mean over the processes; "
        f"load average {os.getloadavg()[0]:.1f} at the end*\n"
    )
    print("| hot path | old | new | new / old |\n|---|---:|---:|---:|")
    for key in results["old"][0]:
        old = statistics.mean(d[key] for d in results["old"])
        new = statistics.mean(d[key] for d in results["new"])
        print(f"| {key} | {old:.2f} | {new:.2f} | {new / old:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
