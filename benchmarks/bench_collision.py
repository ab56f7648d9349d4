"""Collision checks and planning: arm5_pin vs raw Pinocchio, an afternoon OMPL planner, pybullet-planning.

Run: ``python benchmarks/bench_collision.py [--configs N] [--queries Q] [--seed S] [--out FILE] [--part a|b|all]``.

(a) One configuration, the arm against a scene of a table and 5 boxes, self pairs included:
    ``CollisionChecker.in_collision`` (exact, coal) against ``pinocchio.computeCollisions`` on the
    same GeometryModel and pairs called directly; the sphere checker one configuration per call
    and batched (configurations per second, one core). Times are medians over N random
    configurations within the joint limits (default 20,000), called one by one, the three checks in
    turn for each configuration; the batched rate is the best of 5 calls of 200,000.

(b) Planning: Q random start/goal pairs (default 100; both collision free by the exact check) in
    the paper's scene and in a cluttered scene (shelves and boxes from a fixed seed), for

    * ``arm5_pin.planning.plan_path`` (RRT-Connect on the sphere model, edges checked in one
      compiled call, shortened); its planning time (start and goal checks, straight-move test,
      OMPL, shortcuts), and in a second row with the exact continuous coal verification of
      the path added (which the other planners do not do; the timing of the trajectory is in
      neither);
    * "afternoon": OMPL RRT-Connect with a Python validity callback per state calling
      ``pinocchio.computeCollisions`` on the URDF's collision shapes and the scene (all pairs but
      adjacent links), OMPL's default discrete motion validator (1 % of the space's extent), and
      ``simplifySolution()``;
    * pybullet-planning ``plan_joint_motion`` (BiRRT, with self-collisions, adjacent links disabled).

    Success: a path was returned AND it passes arm5_pin's exact continuous check (coal) in the
    scene; the rate is over all queries. Times are per plan; the path length is the joint-space
    length (rad); checks are collision checks per plan (configurations). The planners take the
    queries in turn (query 1 by each, then query 2, ...), so the machine's load falls on all alike.

The machine is shared: times are CPU time of this process by default (``--clock wall`` for wall
time), and ratios between rows of the same run are what to compare.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from arm5_pin import Arm
from arm5_pin.collision import CollisionChecker, Scene, check_motion
from arm5_pin.collision.motion import TOLERANCE
from arm5_pin.planning import plan_path

#: The clock: CPU time of this process (``--clock cpu``, the default: on a shared machine it is
#: what one core spends, unaffected by waiting for the CPU) or wall time (``--clock wall``).
CLOCK = time.process_time
#: Configurations per batched call of the sphere checker, and how many such calls are timed.
BATCH, BATCH_ROUNDS = 200_000, 5


def pct(xs, q):
    xs = sorted(xs)
    if not xs:
        return math.nan
    return xs[min(len(xs) - 1, int(round(q / 100 * (len(xs) - 1))))]


def table(title, header, rows) -> str:
    widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(header)]
    line = "| " + " | ".join(str(h).ljust(w) for h, w in zip(header, widths, strict=True)) + " |"
    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    body = ["| " + " | ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)) + " |" for r in rows]
    return "\n".join([f"\n{title}\n", line, sep, *body])


def five_boxes_scene(seed: int) -> Scene:
    scene = Scene()
    scene.add_plane("table", z=-0.02, allow=["base_link", "link1"])
    r = np.random.default_rng(seed)
    for k in range(5):
        scene.add_box(f"box{k}", r.uniform(0.04, 0.1, 3), r.uniform([-0.3, -0.3, 0.0], [0.3, 0.3, 0.35]))
    return scene


def cluttered_scene(seed: int) -> Scene:
    """The paper's scene with shelves in front of the arm and boxes around it."""
    scene = Scene.paper()
    for k, z in enumerate((0.10, 0.22, 0.34)):
        scene.add_box(f"shelf{k}", (0.12, 0.30, 0.01), (0.0, -0.26, z))
    scene.add_box("post_a", (0.01, 0.01, 0.40), (0.06, -0.11, 0.18))
    scene.add_box("post_b", (0.01, 0.01, 0.40), (-0.06, -0.11, 0.18))
    r = np.random.default_rng(seed)
    for k in range(4):
        scene.add_box(f"box{k}", r.uniform(0.03, 0.07, 3), r.uniform([-0.28, 0.1, 0.25], [0.28, 0.3, 0.4]))
    return scene


# -- (a) single checks -----------------------------------------------------------------------
def bench_checks(arm: Arm, n: int, seed: int) -> str:
    checker = CollisionChecker(arm, five_boxes_scene(seed))
    Q = arm.random_configuration(n, seed)
    model, data, gm, gd = checker.model, checker.data, checker.geometry_model, checker.geometry_data
    raw = pin.computeCollisions

    ours = checker.in_collision
    spheres = checker.spheres.in_collision
    spheres(Q[:10])
    for q in Q[:200]:  # warm up
        ours(q), raw(model, data, gm, gd, q, True), spheres(q)
    # one call of each per configuration, in turn, so that the machine's load falls on all three alike
    calls = (lambda q: raw(model, data, gm, gd, q, True), ours, spheres)
    times: list[list[float]] = [[], [], []]
    for q in Q:
        for f, ts in zip(calls, times, strict=True):
            t = CLOCK()
            f(q)
            ts.append(CLOCK() - t)
    t_raw, t_ours, t_sph = (statistics.median(ts) * 1e6 for ts in times)
    rows = []
    Qb = arm.random_configuration(max(n, BATCH), seed + 1)
    spheres(Qb[:1000])
    rounds = []
    for _ in range(BATCH_ROUNDS):
        t = CLOCK()
        spheres(Qb)
        rounds.append((CLOCK() - t) / len(Qb))
    per_batch = min(rounds)  # the load only ever adds time: the best round is the checker's own speed
    hit = ours(Q)
    rows.append(["raw pinocchio.computeCollisions (same pairs)", f"{t_raw:.1f}", "1.00", f"{1e6 / t_raw:,.0f}"])
    rows.append(
        ["CollisionChecker.in_collision (exact)", f"{t_ours:.1f}", f"{t_ours / t_raw:.2f}", f"{1e6 / t_ours:,.0f}"]
    )
    rows.append(
        ["sphere checker, one configuration per call", f"{t_sph:.2f}", f"{t_sph / t_raw:.3f}", f"{1e6 / t_sph:,.0f}"]
    )
    rows.append(
        [
            f"sphere checker, batched ({len(Qb):,} per call, best of {BATCH_ROUNDS})",
            f"{per_batch * 1e6:.3f}",
            f"{per_batch * 1e6 / t_raw:.4f}",
            f"{1 / per_batch:,.0f}",
        ]
    )
    title = (
        f"(a) one configuration, arm vs table + 5 boxes and self ({checker.n_self_pairs} self + "
        f"{checker.n_scene_pairs} scene pairs), {n:,} random configurations ({hit.mean():.0%} in collision), "
        f"backend {checker.spheres.backend}"
    )
    return table(title, ["check", "median us / config", "x raw", "configs / s"], rows)


# -- (b) planners ----------------------------------------------------------------------------
class Afternoon:
    """OMPL RRT-Connect with a per-state Python callback on Pinocchio + coal (what one writes in an afternoon)."""

    def __init__(self, arm: Arm, scene: Scene, checker: CollisionChecker):
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou

        self.ob, self.og, self.ou = ob, og, ou
        ou.setLogLevel(ou.LOG_NONE)
        # the same shapes and pairs as arm5_pin's checker (with every pair but adjacent links, a
        # shape of the forearm and one of the wrist always touch and every state is invalid)
        self.model = pin.buildModelFromXML(arm.urdf)
        self.data = self.model.createData()
        self.gm = checker.geometry_model.clone()
        self.gd = pin.GeometryData(self.gm)
        self.n = arm.nq
        self.space = ob.RealVectorStateSpace(self.n)
        b = ob.RealVectorBounds(self.n)
        for i in range(self.n):
            b.setLow(i, float(arm.lower[i]))
            b.setHigh(i, float(arm.upper[i]))
        self.space.setBounds(b)
        self.checks = 0

    def valid(self, s) -> bool:
        self.checks += 1
        q = np.array([s[i] for i in range(self.n)])
        return not pin.computeCollisions(self.model, self.data, self.gm, self.gd, q, True)

    def plan(self, q0, q1, seed: int, time_limit: float = 2.0):
        og, ou = self.og, self.ou
        ou.RNG.setSeed(seed)
        ss = og.SimpleSetup(self.space)
        ss.setStateValidityChecker(self.valid)
        a, b = self.space.allocState(), self.space.allocState()
        for i in range(self.n):
            a[i], b[i] = float(q0[i]), float(q1[i])
        ss.setStartAndGoalStates(a, b)
        ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
        self.checks = 0
        t = CLOCK()
        ss.solve(time_limit)
        ok = ss.haveExactSolutionPath()
        if ok:
            ss.simplifySolution()
        dt = CLOCK() - t
        if not ok:
            return None, dt, self.checks
        p = ss.getSolutionPath()
        return np.array([[p.getState(k)[i] for i in range(self.n)] for k in range(p.getStateCount())]), dt, self.checks


class PyBulletPlanning:
    """pybullet-planning's plan_joint_motion (BiRRT) on the same URDF and scene (planes as thin boxes)."""

    def __init__(self, arm: Arm, scene: Scene, checker: CollisionChecker):
        import pybullet_planning as pp

        self.pp = pp
        pp.connect(use_gui=False)
        tmp = Path(tempfile.mkdtemp()) / "arm.urdf"
        tmp.write_text(arm.urdf)
        self.robot = pp.load_pybullet(str(tmp), fixed_base=True)
        self.joints = pp.joints_from_names(self.robot, arm.joint_names)
        self.obstacles = []
        for obj in scene:
            if obj.kind == "plane":
                body = pp.create_box(4.0, 4.0, 0.01)
                pp.set_point(body, (0.0, 0.0, obj.params[3] - 0.005 - 0.006))  # under the plinth
            elif obj.kind == "box":
                body = pp.create_box(*obj.params)
                pp.set_pose(body, (tuple(obj.pose[:3, 3]), pp.quat_from_matrix(obj.pose[:3, :3])))
            else:
                continue
            self.obstacles.append(body)
        # the link pairs arm5_pin checks, less those with a shape pair that always touches (pybullet
        # checks whole links: the forearm and the wrist meet at the wrist); all others disabled
        gm = checker.geometry_model
        checked = {tuple(sorted((checker.names[p.first], checker.names[p.second]))) for p in gm.collisionPairs}
        link = {go.name: checker.names[k] for k, go in enumerate(gm.geometryObjects)}
        checked -= {
            tuple(sorted((link[a], link[b]))) for a, b, why in checker.collision_data.disabled if why == "always"
        }
        index = {name: pp.link_from_name(self.robot, name) for name in arm.link_frames if name != "tool0"}
        index["base_link"] = pp.BASE_LINK
        names = list(index)
        self.disabled = {
            (index[a], index[b])
            for i, a in enumerate(names)
            for b in names[i + 1 :]
            if tuple(sorted((a, b))) not in checked
        }
        self.disabled |= {(b, a) for a, b in self.disabled}

    def plan(self, q0, q1, seed: int, time_limit: float = 2.0):
        import random

        pp = self.pp
        random.seed(seed)
        np.random.seed(seed)  # noqa: NPY002 (pybullet-planning draws from the legacy global generator)
        pp.set_joint_positions(self.robot, self.joints, q0)
        t = CLOCK()
        path = pp.plan_joint_motion(
            self.robot,
            self.joints,
            q1,
            obstacles=self.obstacles,
            self_collisions=True,
            disabled_collisions=self.disabled,
            max_time=time_limit,
        )
        dt = CLOCK() - t
        return (None if path is None else np.array(path)), dt, math.nan


def queries(arm: Arm, checker: CollisionChecker, count: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    Q = arm.random_configuration(5 * count, rng)
    dist, _ = checker.distance(Q)
    free = Q[dist > TOLERANCE]  # free: clearer than the contact tolerance of the continuous check
    return [(free[2 * k], free[2 * k + 1]) for k in range(count)]


def bench_planning(arm: Arm, count: int, seed: int, pybullet_ok: bool) -> str:
    out = []
    for name, scene in (("paper scene", Scene.paper()), ("cluttered scene", cluttered_scene(seed))):
        checker = CollisionChecker(arm, scene)
        qs = queries(arm, checker, count, seed)
        plan_path(arm, qs[0][0], qs[0][1], checker)  # compile and warm up
        planners = [
            ("arm5_pin plan_path", None),
            ("afternoon OMPL + per-state pinocchio/coal", Afternoon(arm, scene, checker)),
        ]
        if pybullet_ok:
            planners.append(("pybullet-planning plan_joint_motion", PyBulletPlanning(arm, scene, checker)))
        stats = {label: {"times": [], "lengths": [], "checks": [], "ok": 0} for label, _ in planners}
        straight, verified = 0, []
        # query by query, every planner in turn: a change in the machine's load falls on all of them
        for k, (q0, q1) in enumerate(qs):
            for label, peer in planners:
                st = stats[label]
                if peer is None:
                    r = plan_path(arm, q0, q1, checker, seed=k, time_limit=2.0)
                    cpu = CLOCK is time.process_time
                    dt = r.planning_cpu if cpu else r.planning_time
                    path, c = r.path, r.checks
                    straight += r.planner == "straight"
                    verified.append(dt + ((r.verify_cpu if cpu else r.verify_time) or 0.0))
                else:
                    path, dt, c = peer.plan(q0, q1, k)
                st["times"].append(dt)
                if path is not None and check_motion(path, checker).free:
                    st["ok"] += 1
                    st["lengths"].append(float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))))
                if c == c:
                    st["checks"].append(c)
        rows, medians = [], {}
        for label, peer in planners:
            st = stats[label]
            times, lengths, checks = st["times"], st["lengths"], st["checks"]
            medians[label] = statistics.median(times)
            rows.append(
                [
                    label,
                    f"{st['ok']}/{len(qs)}",
                    f"{statistics.median(times) * 1e3:.2f}",
                    f"{pct(times, 95) * 1e3:.2f}",
                    f"{statistics.median(lengths):.2f}" if lengths else "-",
                    f"{statistics.median(checks):.0f}" if checks else "n/a",
                ]
            )
            if peer is None:
                rows[-1][0] += f" ({straight} straight)"
                rows.append(
                    [
                        "  plan_path incl. exact coal verification of the path",
                        "",
                        f"{statistics.median(verified) * 1e3:.2f}",
                        f"{pct(verified, 95) * 1e3:.2f}",
                        "",
                        "",
                    ]
                )
                medians["verified"] = statistics.median(verified)
        base = medians["arm5_pin plan_path"]
        for r, label in zip(rows, [planners[0][0], "verified", *[p[0] for p in planners[1:]]], strict=True):
            r.append(f"{medians[label] / base:.1f}")
        out.append(
            table(
                f"(b) planning, {name}: {len(qs)} random start/goal pairs (both free), time limit 2 s",
                [
                    "planner",
                    "success (exact check)",
                    "median ms",
                    "p95 ms",
                    "median length rad",
                    "checks / plan",
                    "median x plan_path",
                ],
                rows,
            )
        )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, default=20_000)
    ap.add_argument("--queries", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu")
    ap.add_argument("--part", choices=("a", "b", "all"), default="all", help="run only part (a) or (b)")
    args = ap.parse_args(argv)
    global CLOCK
    CLOCK = time.process_time if args.clock == "cpu" else time.perf_counter
    arm = Arm.default()
    try:
        import pybullet_planning  # noqa: F401

        pybullet_ok, note = True, "pybullet-planning: installed"
    except ImportError as exc:
        pybullet_ok, note = False, f"pybullet-planning: not installed ({exc}); its row is left out"
    head = (
        f"arm5_pin collision benchmark — Python {platform.python_version()}, pin {pin.__version__}, "
        f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; {args.clock} time; {note}"
    )
    parts = [head]
    if args.part in ("a", "all"):
        parts.append(bench_checks(arm, args.configs, args.seed))
    if args.part in ("b", "all"):
        parts.append(bench_planning(arm, args.queries, args.seed, pybullet_ok))
    text = "\n".join(parts)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
