"""Benchmark of the trajectory planner: planning time and sampling throughput, against ruckig.

Every profile plans the same seeded rest-to-rest 5-joint moves within the paper's arm's limits
(jerk limit 10 x acceleration); ruckig (time-optimal, time-synchronised, same limits) plans them
in the same run. Times are the best of several repeats of a loop over all moves (per plan),
in CPU time of this process (``time.process_time``: other programs on a shared machine do not
count, descheduling does not inflate the numbers);
sampling throughput is time points per second for all 5 joints at once (``sample(t)`` with
1 M times). Prints a markdown table.

    python benchmarks/bench_trajectory.py [--moves 200] [--repeats 5]
"""

from __future__ import annotations

import argparse
import platform
import time
from collections.abc import Callable

import numpy as np
import ruckig

from arm5_pin import Arm
from arm5_pin.trajectory import (
    CubicProfile,
    MovePlanner,
    QuinticProfile,
    SCurveProfile,
    TrapezoidProfile,
    motion_limits,
    plan_move,
    plan_via,
)


def best_per_call(fn: Callable[[], object], calls: int, repeats: int) -> float:
    """Best over ``repeats`` of the mean time (s) of one call of ``fn`` in a loop of ``calls``."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(calls):
            fn()
        best = min(best, (time.process_time() - t0) / calls)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moves", type=int, default=200, help="number of random moves (default 200)")
    ap.add_argument("--repeats", type=int, default=5, help="repeats, best taken (default 5)")
    ap.add_argument("--samples", type=int, default=1_000_000, help="time points per sampling run")
    args = ap.parse_args()

    arm = Arm.default()
    lim = motion_limits(arm.nq, arm)
    rng = np.random.default_rng(2026)
    Q0 = arm.random_configuration(args.moves, rng)
    QF = arm.random_configuration(args.moves, rng)
    v, a, j = lim.velocity, lim.acceleration, lim.jerk
    n = arm.nq

    # -- ruckig, same moves and limits ------------------------------------------------------
    otg = ruckig.Ruckig(n)
    inp = ruckig.InputParameter(n)
    out = ruckig.Trajectory(n)
    inp.current_velocity = inp.current_acceleration = [0.0] * n
    inp.target_velocity = inp.target_acceleration = [0.0] * n
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = v.tolist(), a.tolist(), j.tolist()
    moves = list(zip(Q0, QF, strict=True))
    it = iter(())

    def cycle() -> tuple[np.ndarray, np.ndarray]:
        nonlocal it
        try:
            return next(it)
        except StopIteration:
            it = iter(moves)
            return next(it)

    def ruckig_plan() -> float:
        q0, qf = cycle()
        inp.current_position = q0.tolist()
        inp.target_position = qf.tolist()
        otg.calculate(inp, out)
        return out.duration

    # ruckig's durations, for the check that both planners solve the same problem
    rk_dur = []
    for q0, qf in moves:
        inp.current_position, inp.target_position = q0.tolist(), qf.tolist()
        otg.calculate(inp, out)
        rk_dur.append(out.duration)
    inp_inf = ruckig.InputParameter(n)
    inp_inf.current_velocity = inp_inf.current_acceleration = [0.0] * n
    inp_inf.target_velocity = inp_inf.target_acceleration = [0.0] * n
    inp_inf.max_velocity, inp_inf.max_acceleration = v.tolist(), a.tolist()
    inp_inf.max_jerk = [float("inf")] * n
    rk_trap = []
    for q0, qf in moves:
        inp_inf.current_position, inp_inf.target_position = q0.tolist(), qf.tolist()
        otg.calculate(inp_inf, out)
        rk_trap.append(out.duration)
    sc_dur = [SCurveProfile.from_limits(q0, qf, v, a, j).duration for q0, qf in moves]
    tr_dur = [TrapezoidProfile.from_limits(q0, qf, v, a).duration for q0, qf in moves]
    dev_sc = max(abs(x / y - 1) for x, y in zip(sc_dur, rk_dur, strict=True))
    dev_tr = max(abs(x / y - 1) for x, y in zip(tr_dur, rk_trap, strict=True))

    calls, reps = args.moves, args.repeats
    t_rk = best_per_call(ruckig_plan, calls, reps)

    planner = MovePlanner(arm)
    planner_tr = MovePlanner(arm, profile="trapezoid")

    def sc_planner() -> object:
        q0, qf = cycle()
        return planner.plan(q0, qf)

    def tr_planner() -> object:
        q0, qf = cycle()
        return planner_tr.plan(q0, qf)

    def sc() -> object:
        q0, qf = cycle()
        return SCurveProfile.from_limits(q0, qf, v, a, j)

    def sc_built() -> object:
        q0, qf = cycle()
        p = SCurveProfile.from_limits(q0, qf, v, a, j)
        p.sample(0.0)  # builds the piecewise coefficients
        return p

    def sc_arm() -> object:
        q0, qf = cycle()
        return plan_move(q0, qf, profile="scurve", arm=arm)

    def tr() -> object:
        q0, qf = cycle()
        return TrapezoidProfile.from_limits(q0, qf, v, a)

    def cub() -> object:
        q0, qf = cycle()
        return plan_move(q0, qf, profile="cubic", velocity_limit=v, acceleration_limit=a, jerk_limit=j)

    def qui() -> object:
        q0, qf = cycle()
        return plan_move(q0, qf, profile="quintic", velocity_limit=v, acceleration_limit=a, jerk_limit=j)

    def phase() -> object:
        q0, qf = cycle()
        return plan_move(q0, qf, profile="scurve", velocity_limit=v, acceleration_limit=a, jerk_limit=j, sync="phase")

    W = np.vstack([Q0[0], 0.5 * (Q0[0] + QF[0]) + 0.1 * np.sign(arm.neutral() - Q0[0]), QF[0], Q0[1]])
    W = arm.clip_to_limits(W)

    plans = [
        ("ruckig 0.19 (time-optimal, 5 joints)", t_rk),
        (
            "S-curve `MovePlanner(arm).plan` (limits checked once, like ruckig's)",
            best_per_call(sc_planner, calls, reps),
        ),
        ("S-curve `SCurveProfile.from_limits` (limits checked per call)", best_per_call(sc, calls, reps)),
        ("S-curve + coefficients built (first `sample`)", best_per_call(sc_built, calls, reps)),
        ("S-curve `plan_move(arm=...)` (checks q0, qf in range)", best_per_call(sc_arm, calls, reps)),
        ("S-curve `plan_move(sync='phase')`", best_per_call(phase, calls, reps)),
        ("trapezoid `MovePlanner(arm, profile='trapezoid').plan`", best_per_call(tr_planner, calls, reps)),
        ("trapezoid `TrapezoidProfile.from_limits`", best_per_call(tr, calls, reps)),
        ("cubic `plan_move(profile='cubic')` (limits -> T)", best_per_call(cub, calls, reps)),
        ("quintic `plan_move(profile='quintic')` (limits -> T)", best_per_call(qui, calls, reps)),
        (
            "cubic spline `plan_via`, 4 waypoints (limits -> times)",
            best_per_call(lambda: plan_via(W, kind="cubic", arm=arm), max(calls // 20, 5), reps),
        ),
        (
            "quintic spline `plan_via`, 4 waypoints (limits -> times)",
            best_per_call(lambda: plan_via(W, kind="quintic", arm=arm), max(calls // 20, 5), reps),
        ),
    ]

    # -- sampling throughput ---------------------------------------------------------------------
    q0, qf = moves[0]
    trajs = {
        "cubic": CubicProfile(q0, qf, 1.0),
        "quintic": QuinticProfile(q0, qf, 1.0),
        "trapezoid": TrapezoidProfile.from_limits(q0, qf, v, a),
        "S-curve": SCurveProfile.from_limits(q0, qf, v, a, j),
        "cubic spline (3 segments)": plan_via(W, kind="cubic", arm=arm),
        "quintic spline (3 segments)": plan_via(W, kind="quintic", arm=arm),
    }
    rates = {}
    for name, traj in trajs.items():
        t = np.linspace(0.0, traj.duration, args.samples)
        traj.sample(t[:10])
        dt = best_per_call(lambda traj=traj, t=t: traj.sample(t), 1, max(reps // 2, 2))
        rates[name] = args.samples / dt
    inp.current_position, inp.target_position = q0.tolist(), qf.tolist()
    otg.calculate(inp, out)
    t_r = np.linspace(0.0, out.duration, 20_000).tolist()

    def ruckig_sample() -> None:
        at = out.at_time
        for x in t_r:
            at(x)

    rates["ruckig `Trajectory.at_time` (Python loop)"] = len(t_r) / best_per_call(ruckig_sample, 1, 2)

    # -- table -------------------------------------------------------------------------------------
    print(f"## Trajectory planning ({args.moves} random rest-to-rest moves of the paper's arm, 5 joints)")
    print()
    print(f"Python {platform.python_version()}, numpy {np.__version__}, ruckig 0.19; best of {reps} runs, CPU time.")
    print(
        f"Durations vs ruckig: S-curve max relative deviation {dev_sc:.1e}, trapezoid (ruckig with "
        f"infinite jerk) {dev_tr:.1e}."
    )
    print()
    print("| planner | time per plan (us) | ratio to ruckig |")
    print("|---|---:|---:|")
    for name, t in plans:
        print(f"| {name} | {t * 1e6:.1f} | {t / t_rk:.2f} |")
    print()
    print("| sampling (5 joints, q, qd, qdd, qddd) | time points per second |")
    print("|---|---:|")
    for name, r in rates.items():
        print(f"| {name} | {r:.3g} |")
    print()
    t_sc = plans[1][1]
    t_built = plans[3][1]
    sc_rate = rates["S-curve"]
    print(
        f"Goal: synchronised 5-joint S-curve plan within 2x ruckig: {t_sc / t_rk:.2f}x "
        f"({'met' if t_sc <= 2 * t_rk else 'NOT met'}; with the coefficients built: "
        f"{t_built / t_rk:.2f}x)."
    )
    slowest = min(r for name, r in rates.items() if not name.startswith("ruckig"))
    print(
        f"Goal: sampling >= 1e6 points/s: slowest profile {slowest:.3g}/s "
        f"({'met' if slowest >= 1e6 else 'NOT met'}; S-curve {sc_rate:.3g}/s)."
    )


if __name__ == "__main__":
    main()
