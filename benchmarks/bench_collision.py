"""Collision checks and planning: arm5_pin vs raw Pinocchio, an afternoon OMPL planner, pybullet-planning.

Run: ``python benchmarks/bench_collision.py [--configs N] [--queries Q] [--seed S] [--out FILE] [--part a|b|c|all]
[--mbm-queries M] [--arms "paper arm,UR5,Panda"]``.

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
      OMPL, shortcuts), and in a second row its ``total_time``, what the caller waits for: the
      planning, the final check of the path and the timing of the trajectory (the other
      planners neither check nor time their paths);
    * "afternoon": OMPL RRT-Connect with a Python validity callback per state calling
      ``pinocchio.computeCollisions`` on the URDF's collision shapes and the scene (all pairs but
      adjacent links), OMPL's default discrete motion validator (1 % of the space's extent), and
      ``simplifySolution()``;
    * pybullet-planning ``plan_joint_motion`` (BiRRT, with self-collisions, adjacent links disabled).

    Success: a path was returned AND it passes arm5_pin's exact continuous check (coal) in the
    scene; the rate is over all queries. Times are per plan; the path length is the joint-space
    length (rad); checks are collision checks per plan (configurations). The planners take the
    queries in turn (query 1 by each, then query 2, ...), so the machine's load falls on all alike.

(c) MotionBenchMaker-like problem sets for the paper's arm, UR5 and Panda (example-robot-data, their
    SRDFs): a table with objects on it, a shelf, a cage, scaled by the arm's reach, on the ground;
    M random start/goal pairs each (default 30; both free on the meshes), ``plan_path`` and the
    afternoon planner in turn. Every returned path (``plan_path``: the timed trajectory) is checked
    by the benchmark's own BVH check on the URDF's meshes (:class:`MeshValidator`: raw Pinocchio
    and coal, not the package's checker) at 0.005 rad / 1 mm, and the colliding ones are counted.
    Solvable: some planner's path passed that check, or ``plan_path`` with a long budget and a small
    clearance found one that does. VAMP (``vamp-planner``) would be the speed anchor; its row is
    there only where it is installed (the title says why not).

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
        self.model = pin.Model(arm.model)  # the arm's joints (a URDF's locked joints stay locked)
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
                    verified.append(r.total_cpu if cpu else r.total_time)
                else:
                    path, dt, c = peer.plan(q0, q1, k)
                st["times"].append(dt)
                if path is not None and check_motion(path, checker).success:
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
                        "  plan_path total_time (planning + final check + timing)",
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


# -- (c) MotionBenchMaker-like problem sets on URDF arms -------------------------------------
#: The arms of part (c): label -> (builder, SRDF of the independent check or None).
def _mbm_arms() -> dict[str, tuple]:
    from _common import ROBOTS

    return {
        "paper arm": (Arm.default, None),
        "UR5": (
            lambda: Arm.from_urdf(ROBOTS / "ur_description/urdf/ur5_robot.urdf", tip="tool0"),
            ROBOTS / "ur_description/srdf/ur5.srdf",
        ),
        "Panda": (
            lambda: Arm.from_urdf(ROBOTS / "panda_description/urdf/panda.urdf", tip="panda_hand_tcp"),
            ROBOTS / "panda_description/srdf/panda.srdf",
        ),
    }


def reach_of(arm: Arm) -> float:
    """L (m): the farthest the tool gets from the base in 300 random configurations."""
    return float(np.max(np.linalg.norm(arm.fk(arm.random_configuration(300, 0))[:, :3, 3], axis=1)))


def mbm_scenes(arm: Arm, seed: int) -> dict[str, Scene]:
    """Three problem sets in the spirit of MotionBenchMaker, scaled by the arm's reach L: a table with
    objects on it, a shelf, a cage. Each stands on the ground (z = 0; the arm's first two links may
    touch it)."""
    L = reach_of(arm)
    r = np.random.default_rng(seed)
    base = list(arm.link_frames[:2])

    def ground() -> Scene:
        s = Scene()
        s.add_plane("ground", z=0.0, allow=base)
        return s

    table = ground()
    top = 0.25 * L
    table.add_box("table", (0.5 * L, 1.2 * L, 0.04 * L), (0.6 * L, 0.0, top - 0.02 * L))
    for k in range(4):
        h = r.uniform(0.08, 0.25) * L
        xy = (r.uniform(0.4, 0.8) * L, r.uniform(-0.5, 0.5) * L)
        if k % 2:
            table.add_cylinder(f"can{k}", r.uniform(0.03, 0.06) * L, h, (*xy, top + h / 2))
        else:
            table.add_box(f"box{k}", (*(r.uniform(0.05, 0.12, 2) * L), h), (*xy, top + h / 2))
    shelf = ground()
    x0, w, d = 0.55 * L, 0.9 * L, 0.35 * L  # front edge, width, depth
    shelf.add_box("back", (0.02 * L, w, 1.1 * L), (x0 + d, 0.0, 0.55 * L))
    for side in (-1, 1):
        shelf.add_box(f"side{side:+d}", (d, 0.02 * L, 1.1 * L), (x0 + d / 2, side * w / 2, 0.55 * L))
    for k, z in enumerate((0.15, 0.45, 0.75, 1.05)):
        shelf.add_box(f"board{k}", (d, w, 0.02 * L), (x0 + d / 2, 0.0, z * L))
    shelf.add_box("book", (0.1 * L, 0.05 * L, 0.2 * L), (x0 + 0.1 * L, r.uniform(-0.3, 0.3) * L, 0.56 * L))
    cage = ground()
    for i, (x, y) in enumerate(((0.45, 0.45), (0.45, -0.45), (-0.45, 0.45), (-0.45, -0.45))):
        cage.add_cylinder(f"post{i}", 0.025 * L, 1.2 * L, (x * L, y * L, 0.6 * L))
    for i, (x, y, sx, sy) in enumerate(
        ((0.45, 0, 0.03, 0.9), (-0.45, 0, 0.03, 0.9), (0, 0.45, 0.9, 0.03), (0, -0.45, 0.9, 0.03))
    ):
        cage.add_box(f"bar{i}", (sx * L, sy * L, 0.03 * L), (x * L, y * L, 1.2 * L))
        cage.add_box(f"rail{i}", (sx * L, sy * L, 0.03 * L), (x * L, y * L, 0.5 * L))
    return {"table + objects": table, "shelf": shelf, "cage": cage}


class MeshValidator:
    """The benchmark's own check on the URDF's meshes: raw ``pin.buildGeomFromUrdfString`` geometry (coal
    BVH meshes), the scene as coal shapes (a plane as a 40 m block under it), every arm shape against
    every object (less the links an object allows), self pairs of non-adjacent links less the SRDF's
    (read from the file here) and pairs touching in 95 % of 200 random configurations. A motion is
    sampled so that no joint moves more than 0.005 rad and, bounded from the link frames, no point
    of any shape more than 1 mm between samples; every sample is collided."""

    STEP_RAD, STEP_M = 0.005, 0.001

    def __init__(self, arm: Arm, scene: Scene, srdf: Path | None) -> None:
        import xml.etree.ElementTree as ET

        import coal

        self.model = arm.model
        self.data = self.model.createData()
        gm = pin.buildGeomFromUrdfString(self.model, arm.urdf, pin.GeometryType.COLLISION)
        n_arm = gm.ngeoms
        link = [self.model.frames[go.parentFrame].name for go in gm.geometryObjects]

        def radius(geom) -> float:
            if isinstance(geom, coal.BVHModelBase):
                return float(np.max(np.linalg.norm(np.asarray(geom.vertices()), axis=1)))
            geom.computeLocalAABB()
            box = geom.aabb_local
            return float(np.linalg.norm(np.maximum(np.abs(box.min_), np.abs(box.max_))))

        self.radius = np.array([radius(go.geometry) for go in gm.geometryObjects])
        self.joint = np.array([go.parentJoint for go in gm.geometryObjects], dtype=int)
        for obj in scene:
            T, p = np.asarray(obj.pose, float), obj.params
            if obj.kind == "plane":
                n = np.asarray(p[:3], float)
                T = np.eye(4)
                T[:3, :3] = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), n).matrix()
                T[:3, 3] = n * (float(p[3]) - 10.0)
                geom = coal.Box(40.0, 40.0, 20.0)
            elif obj.kind == "box":
                geom = coal.Box(*p)
            elif obj.kind == "cylinder":
                geom = coal.Cylinder(p[0], p[1])
            else:
                geom = coal.Sphere(p[0])
            gm.addGeometryObject(pin.GeometryObject(obj.name, 0, 0, pin.SE3(T[:3, :3], T[:3, 3]), geom))
        srdf_pairs = set()
        if srdf is not None:
            root = ET.parse(srdf).getroot()
            srdf_pairs = {frozenset((e.get("link1"), e.get("link2"))) for e in root.iter("disable_collisions")}
        adjacent = set()
        for j in range(1, self.model.njoints):
            child = {f.name for f in self.model.frames if f.parentJoint == j}
            parent = {f.name for f in self.model.frames if f.parentJoint == self.model.parents[j]}
            adjacent |= {frozenset((a, b)) for a in child for b in parent}
        pairs = [
            (a, b)
            for a in range(n_arm)
            for b in range(a + 1, n_arm)
            if self.joint[a] != self.joint[b] and frozenset((link[a], link[b])) not in srdf_pairs | adjacent
        ]
        gd = pin.GeometryData(gm)
        hits = np.zeros(len(pairs))
        Q = arm.random_configuration(200, 0)
        for q in Q:
            pin.updateGeometryPlacements(self.model, self.data, gm, gd, q)
            X = [coal.Transform3s(M.rotation, M.translation) for M in gd.oMg]
            for k, (a, b) in enumerate(pairs):
                ga, gb = gm.geometryObjects[a].geometry, gm.geometryObjects[b].geometry
                hits[k] += coal.collide(ga, X[a], gb, X[b], coal.CollisionRequest(), coal.CollisionResult())
        for (a, b), h in zip(pairs, hits, strict=True):
            if h < 0.95 * len(Q):
                gm.addCollisionPair(pin.CollisionPair(a, b))
        for k, obj in enumerate(scene):
            for g in range(n_arm):
                if link[g] not in obj.allow and self.joint[g] != 0:
                    gm.addCollisionPair(pin.CollisionPair(g, n_arm + k))
        self.gm, self.gd, self.n_arm = gm, pin.GeometryData(gm), n_arm

    def collides(self, q: np.ndarray, margin: float = 0.0) -> bool:
        for r in self.gd.collisionRequests:
            r.security_margin = margin
        return bool(pin.computeCollisions(self.model, self.data, self.gm, self.gd, q, True))

    def _frames(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        R = np.empty((len(Q), self.model.njoints, 3, 3))
        t = np.empty((len(Q), self.model.njoints, 3))
        for k, q in enumerate(Q):
            pin.forwardKinematics(self.model, self.data, q)
            for j, M in enumerate(self.data.oMi):
                R[k, j], t[k, j] = M.rotation, M.translation
        return R, t

    def path_collides(self, motion) -> bool:
        """Whether a trajectory (``duration``, ``sample``) or a ``(K, n)`` path touches the meshes."""
        if hasattr(motion, "sample"):
            T = float(motion.duration)
            vmax = float(np.max(np.abs(motion.sample(np.linspace(0.0, T, 2001)).qd)))
            Q = motion.sample(np.linspace(0.0, T, max(2, int(np.ceil(1.2 * T * vmax / self.STEP_RAD)) + 1))).q
        else:
            Q = np.asarray(motion, dtype=float)
            dense = [Q[:1]]
            for a, b in zip(Q[:-1], Q[1:], strict=True):
                m = max(1, int(np.ceil(np.max(np.abs(b - a)) / self.STEP_RAD)))
                dense.append(a + (np.arange(1, m + 1) / m)[:, None] * (b - a))
            Q = np.concatenate(dense)
        R, t = self._frames(Q)
        g = self.joint[: self.n_arm]
        moved = (
            np.linalg.norm(np.diff(t[:, g], axis=0), axis=-1)
            + np.linalg.norm(np.diff(R[:, g], axis=0), axis=(-2, -1)) * self.radius[: self.n_arm]
        )
        for k in range(len(Q) - 1):
            m = max(1, int(np.ceil(float(moved[k].max()) / self.STEP_M)))
            for s_ in np.arange(m) / m:
                if self.collides(Q[k] + s_ * (Q[k + 1] - Q[k])):
                    return True
        return self.collides(Q[-1])


def mbm_queries(arm: Arm, meshes: MeshValidator, checker: CollisionChecker, count: int, seed: int):
    """``count`` random start/goal pairs, both free on the meshes by more than the contact tolerance."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < 2 * count:
        for q in arm.random_configuration(4 * count, rng):
            if not meshes.collides(q, TOLERANCE) and not checker.in_collision(q):
                out.append(q)
    return [(out[2 * k], out[2 * k + 1]) for k in range(count)]


#: Seconds of the long-budget plan that decides whether a query nobody solved is solvable.
ORACLE_S = 5.0


def bench_mbm(count: int, seed: int, arms: list[str]) -> str:
    try:
        import vamp  # noqa: F401

        vamp_note = "VAMP: installed, but its robots and scenes are not wired into this table yet"
    except ImportError:
        vamp_note = (
            "VAMP: not installed (vamp-planner 0.6.4 is an sdist whose CMake downloads CPM.cmake, and through "
            "it its other dependencies, from GitHub at build time; this machine reaches only the package "
            "registries), so it has no row"
        )
    rows = []
    for label in arms:
        build, srdf = _mbm_arms()[label]
        arm = build()
        for sname, scene in mbm_scenes(arm, seed).items():
            checker = CollisionChecker(arm, scene)
            meshes = MeshValidator(arm, scene, srdf)
            qs = mbm_queries(arm, meshes, checker, count, seed)
            plan_path(arm, qs[0][0], qs[0][1], checker)  # compile and warm up
            afternoon = Afternoon(arm, scene, checker)
            st = {
                k: {"ok": [], "bad": 0, "cpu": [], "wall": [], "tcpu": []}
                for k in ("arm5_pin plan_path", "afternoon OMPL + per-state pinocchio/coal")
            }
            solvable = []
            for k, (q0, q1) in enumerate(qs):
                found = False
                for name in list(st) if k % 2 == 0 else list(st)[::-1]:
                    s = st[name]
                    w, c = time.perf_counter(), time.process_time()
                    if name.startswith("arm5"):
                        r = plan_path(arm, q0, q1, checker, seed=k, time_limit=2.0)
                        path = r.trajectory if r.success else None
                        s["cpu"].append(r.planning_cpu)
                        s["tcpu"].append(r.total_cpu)
                        s["wall"].append(r.total_time)
                    else:
                        path, dt, _ = afternoon.plan(q0, q1, k)
                        s["wall"].append(time.perf_counter() - w)
                        s["cpu"].append(time.process_time() - c)
                        s["tcpu"].append(time.process_time() - c)
                    if path is None:
                        s["ok"].append(False)
                        continue
                    bad = meshes.path_collides(path)
                    s["bad"] += bad
                    s["ok"].append(not bad)
                    found |= not bad
                if not found:  # a long budget with a small clearance decides whether it is solvable
                    r = plan_path(arm, q0, q1, checker, seed=k, time_limit=ORACLE_S, clearance=0.0005)
                    found = r.success and not meshes.path_collides(r.trajectory)
                solvable.append(found)
            n_solv = sum(solvable)
            for name, s in st.items():
                ok = sum(o and v for o, v in zip(s["ok"], solvable, strict=True))

                # times of the solvable queries (on the others every planner runs out of time)
                cpu, tcpu, wall = (
                    [x for x, v in zip(s[key], solvable, strict=True) if v] or [math.nan]
                    for key in ("cpu", "tcpu", "wall")
                )
                rows.append(
                    [
                        label,
                        sname,
                        name,
                        f"{100 * ok / max(1, n_solv):.0f} % ({ok}/{n_solv})",
                        f"{s['bad']}/{sum(s['ok']) + s['bad']}",
                        f"{statistics.median(cpu) * 1e3:.1f}",
                        f"{statistics.median(tcpu) * 1e3:.1f} / {pct(tcpu, 95) * 1e3:.1f}",
                        f"{statistics.median(wall) * 1e3:.1f} / {pct(wall, 95) * 1e3:.1f}",
                    ]
                )
            print(f"  (c) {label}, {sname}: done", file=sys.stderr)
    title = (
        f"(c) MotionBenchMaker-like problem sets: {count} random start/goal pairs per arm and scene (both free on "
        "the meshes), time limit 2 s; every returned path checked by the benchmark's own BVH check on the URDF "
        "meshes (0.005 rad / 1 mm); solvable: some planner's path passed that check, or plan_path with "
        f"{ORACLE_S:g} s and 0.5 mm clearance found one; times over the solvable queries; colliding: returned paths "
        f"that touch / returned paths. {vamp_note}."
    )
    header = [
        "arm",
        "scene",
        "planner",
        "success on solvable",
        "colliding / returned",
        "planning CPU median ms",
        "total CPU median / p95 ms",
        "total wall median / p95 ms",
    ]
    return table(title, header, rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, default=20_000)
    ap.add_argument("--queries", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu")
    ap.add_argument("--part", choices=("a", "b", "c", "all"), default="all", help="run only part (a), (b) or (c)")
    ap.add_argument("--mbm-queries", type=int, default=30, help="queries per arm and scene in part (c)")
    ap.add_argument("--arms", default="paper arm,UR5,Panda", help="arms of part (c), comma-separated")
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
    if args.part in ("c", "all"):
        parts.append(bench_mbm(args.mbm_queries, args.seed, [a.strip() for a in args.arms.split(",")]))
    text = "\n".join(parts)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
