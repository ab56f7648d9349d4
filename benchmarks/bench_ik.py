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
from _common import judge, time_solves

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
    q_seed = default_seed(arm)
    cf = closed_form_solver(arm)
    assert cf is not None
    rows: list[dict] = []
    print(f"solving {args.targets} targets ...", file=sys.stderr)

    rows.append(
        time_solves(
            arm,
            "arm5_pin solve_ik, DLS from the fixed seed",
            lambda T: solve_ik(arm, T, "pose", q_seed, closed_form=False).q,
            targets,
        )
    )
    rows.append(
        time_solves(
            arm,
            "arm5_pin solve_ik, seeded by the closed form",
            lambda T: solve_ik(arm, T, "pose", q_seed).q,
            targets,
        )
    )

    def cf_single(T: np.ndarray) -> np.ndarray | None:
        s = cf.solve_pose(T, q_ref=q_seed)
        return s[0] if len(s) else None

    rows.append(time_solves(arm, "arm5_pin closed form, single call", cf_single, targets))

    # batched closed form: one call for all targets
    qb, valid = cf.solve_pose_batch(targets, q_ref=q_seed)
    walls = []
    for _ in range(15):
        t = time.perf_counter()
        qb, valid = cf.solve_pose_batch(targets, q_ref=q_seed)
        walls.append(time.perf_counter() - t)
    wall = statistics.median(walls)
    judged = [judge(arm, qb[k, 0] if valid[k, 0] else None, targets[k]) for k in range(len(targets))]
    n = len(targets)
    rows.append(
        {
            "name": f"arm5_pin closed form, batched ({n} per call)",
            "success": sum(j[0] for j in judged) / n,
            "within": sum(j[1] for j in judged) / n,
            "reached": sum(j[2] for j in judged) / n,
            "median_us": wall / n * 1e6,
            "p95_us": math.nan,
            "rate": n / wall,
        }
    )
    big = np.tile(targets, (max(1, 100_000 // n), 1, 1))
    cf.solve_pose_batch(big, q_ref=q_seed)
    walls = []
    for _ in range(5):
        t = time.perf_counter()
        cf.solve_pose_batch(big, q_ref=q_seed)
        walls.append(time.perf_counter() - t)
    wall_big = statistics.median(walls)
    rows.append(
        {
            "name": f"arm5_pin closed form, batched ({len(big)} per call)",
            "success": rows[-1]["success"],
            "within": rows[-1]["within"],
            "reached": rows[-1]["reached"],
            "median_us": wall_big / len(big) * 1e6,
            "p95_us": math.nan,
            "rate": len(big) / wall_big,
        }
    )

    rows.append(time_solves(arm, "Pinocchio CLIK example loop", pinocchio_clik(arm, q_seed), targets))

    try:
        ets = rtb_ets(arm)
    except Exception as exc:  # noqa: BLE001 - report any import failure
        print(f"  roboticstoolbox not available: {exc}", file=sys.stderr)
        ets = None
    if ets is not None:
        rows.append(
            time_solves(
                arm,
                "roboticstoolbox ETS.ik_LM (C++)",
                lambda T: ets.ik_LM(T, q0=q_seed, ilimit=30, slimit=1, tol=5e-13, joint_limits=True).q,
                targets,
            )
        )
        rows.append(
            time_solves(
                arm,
                "roboticstoolbox ETS.ik_LM (C++), slimit=100 (random restarts)",
                lambda T: ets.ik_LM(T, q0=q_seed, ilimit=30, slimit=100, tol=5e-13, joint_limits=True).q,
                targets,
            )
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

            rows.append(time_solves(arm, "ikpy inverse_kinematics", ikpy_solve, targets))

    ref = next((r for r in rows if r["name"] == "roboticstoolbox ETS.ik_LM (C++)"), None)
    lines = [
        f"IK of {n} FK-made targets within the limits (pose mode; success = position <= 1e-6 m, "
        "orientation <= 1e-6 rad and within the limits, judged by this script)",
        "",
        f"Python {platform.python_version()}, Pinocchio {pin.__version__}, numpy {np.__version__}, "
        f"kernels compiled (numba): {_numba.ENABLED}",
        "",
        "| solver | success | within limits | reached (limits ignored) | median per solve (us) | p95 (us) "
        "| solves/s | median vs rtb ik_LM |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        ratio = (
            f"{ref['median_us'] / r['median_us']:.2f}x faster"
            if ref and r["median_us"] <= ref["median_us"]
            else (f"{r['median_us'] / ref['median_us']:.2f}x slower" if ref else "-")
        )
        p95 = "-" if math.isnan(r["p95_us"]) else f"{r['p95_us']:.1f}"
        lines.append(
            f"| {r['name']} | {100 * r['success']:.1f}% | {100 * r['within']:.1f}% | "
            f"{100 * r['reached']:.1f}% | "
            f"{r['median_us']:.2f} | {p95} | {r['rate']:,.0f} | {ratio} |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text, encoding="utf-8")
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
