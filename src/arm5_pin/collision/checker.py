"""`CollisionChecker`: exact collision and distance queries (Pinocchio + coal) and the fast sphere check.

The exact check runs ``pinocchio.computeCollisions`` / ``computeDistances`` on one
``GeometryModel`` that holds the arm's collision shapes and the scene's objects, with these
pairs: the arm's self pairs (computed, see :mod:`.geometry`) and every shape of a moving link
against every scene object, less the contacts that are allowed:

* the links a scene object lists in its ``allow``, and the ``(link, object)`` pairs of the
  checker's ``allow`` (a name that is no link of the arm, or no object, is an error);
* the ground the arm stands on: a shape that touches an object in *every* configuration (the
  base on the table; a base servo that turns about the table's normal) is found when the checker
  is built, by a proof from the chain, not by sampling (:func:`_resting`), allowed for that
  shape only and listed in one INFO log line (and in :attr:`CollisionChecker.ground`).
  ``strict=True`` finds none: such contacts then collide in every configuration.

A shape that the same proof shows apart from an object in every configuration (fixed to the base
and apart, or turning about the table's normal above it) is not paired with it.

:meth:`CollisionChecker.in_collision` has a broad phase (:meth:`CollisionChecker._broad_phase`):
scene objects in a static tree of bounding boxes, the arm's moving shapes in another, so that a
check costs about the same with 5 objects as with 80 and stays near 20 us with 1,000 small boxes
on the paper's arm (``benchmarks/bench_exact_scaling.py``); its answer is the full pair loop's.
``check`` and ``distance`` visit every pair.
The sphere model (:attr:`CollisionChecker.spheres`) is built on the same pairs.

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> from arm5_pin.collision import CollisionChecker, Scene
    >>> arm = Arm.default()
    >>> checker = CollisionChecker(arm, Scene.paper())
    >>> checker.in_collision(np.radians([90, 90, 0, 0, 90]))   # the arm upright
    False
    >>> report = checker.check(np.radians([90, 0, -30, 0, 90]))  # leaning down onto the table
    >>> report.in_collision, [pair for pair in report.links if "table" in pair]
    (True, [('link5', 'table')])
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .. import _validate as v
from .._deprecation import renamed
from ..exceptions import CollisionError
from .errors import CollisionInputError
from .geometry import arm_geometry, collision_data, link_of
from .motion import TOLERANCE, MotionReport, check_motion
from .query import CollisionReport, Contact, DistanceReport
from .scene import Scene
from .spheres import BOX, CYLINDER, PLANE, SPHERE, Backend, SphereChecker

log = logging.getLogger(__name__)

#: Default growth (m) of the spheres for the planner's state and edge checks.
PLANNING_INFLATE = 0.005
#: Scenes with at least this many objects that every moving shape is checked against put them in
#: the exact check's broad phase (a tree of bounding boxes); below, the pair loop is faster
#: (``benchmarks/bench_exact_scaling.py``).
BROAD_PHASE_MIN = 3

#: Largest tilt (rad) of a joint axis from an object's normal for which a resting contact is still
#: proven (the tilt's effect on the height is bounded and taken off the contact, see _rests_on).
GROUND_TILT = 1e-3
_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")


def _joint_axis(jm) -> np.ndarray | None:
    """The unit axis (in the joint's frame) of a revolute joint, None for any other joint."""
    name = jm.shortname()
    if name not in _REVOLUTE:
        return None
    if name == "JointModelRevoluteUnaligned":
        a = np.asarray(jm.extract().axis, dtype=float)
        return a / np.linalg.norm(a)
    return np.eye(3)["XYZ".index(name[-1])]


def _corners(geom) -> np.ndarray:
    """The 8 corners (m) of a shape's axis-aligned box in its own frame (the box contains the shape)."""
    geom.computeLocalAABB()
    lo, hi = np.asarray(geom.aabb_local.min_, float), np.asarray(geom.aabb_local.max_, float)
    return np.array([[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])


def _collide(ga, Ma: pin.SE3, gb, Mb: pin.SE3) -> bool:
    import coal

    res = coal.CollisionResult()
    ta = coal.Transform3s(Ma.rotation, Ma.translation)
    tb = coal.Transform3s(Mb.rotation, Mb.translation)
    return bool(coal.collide(ga, ta, gb, tb, coal.CollisionRequest(), res))


def _chain(model: pin.Model, data: pin.Data, go: pin.GeometryObject) -> tuple:
    """What :func:`_resting` needs of a shape's chain, once per shape: the joints from the base, the
    shape's placement, the world axes of its joints (None: a joint that is not revolute), how far
    its points can be from each joint's origin (m), and the corners of its bounding box (world, m)."""
    chain = []
    j = go.parentJoint
    while j > 0:
        chain.append(j)
        j = model.parents[j]
    chain.reverse()  # from the base down to the shape's joint
    Mg = data.oMi[go.parentJoint] * go.placement
    axes = []
    for k in chain:
        a = _joint_axis(model.joints[k])
        if a is None:
            axes = None
            break
        axes.append(data.oMi[k].rotation @ a)
    corners = _corners(go.geometry)
    extent = float(np.max(np.linalg.norm((go.placement.rotation @ corners.T).T + go.placement.translation, axis=1)))
    # reach[i]: how far any point of the shape can be from the origin of chain joint i (links below, shape)
    links = [float(np.linalg.norm(model.jointPlacements[k].translation)) for k in chain]
    reach = [extent + sum(links[i + 1 :]) for i in range(len(chain))]
    world = (Mg.rotation @ corners.T).T + Mg.translation
    return chain, Mg, None if axes is None else np.array(axes).reshape(-1, 3), reach, world


def _resting(model: pin.Model, data: pin.Data, go: pin.GeometryObject, obj, chain: tuple | None = None) -> str:
    """Whether shape ``go`` of the arm touches scene object ``obj`` in every configuration, in none,
    or either: ``"always"``, ``"never"`` or ``""`` (not proven), by a proof from the chain.

    ``data`` holds the joint placements of one reference configuration. The answer holds for any
    joint values (limits are not used) and is given only where it follows from the chain:

    * the shape is fixed to the base (no joint moves it): as it is now, it is always;
    * ``obj`` is a plane (half space ``n . x <= d``) and every joint that moves the shape is
      revolute about an axis parallel to ``n``: a turn about such an axis keeps the height
      ``n . x`` of every point, so a shape below the plane stays below it and one above it stays
      above. An axis tilted by e (at most :data:`GROUND_TILT`) moves a point at distance L from
      its joint by at most 2 L sin(e) in height (tilts add up down the chain): the contact (or the
      gap) must hold with the plane moved by that much;
    * ``obj`` is a box and the same holds for the plane of one of its faces: a shape that never
      reaches that plane never touches the box; one that always does touches it always if in
      addition every point of the shape stays inside the box's other faces in every
      configuration: above the opposite face (the shape's lowest point, from its bounding box,
      less the same height bound) and within the side faces (every point is within the sum of
      the link lengths and the shape's extent from the first joint's origin, which no joint moves).

    Anything else (a prismatic joint, an axis not parallel to a face normal, cylinders, spheres,
    meshes as objects) is not proven, and the pair is checked: sampling configurations is no proof.
    """
    import coal

    chain, Mg, axes, reach, world = _chain(model, data, go) if chain is None else chain
    if not chain:
        touch = _collide(go.geometry, Mg, obj.geometry, pin.SE3(obj.pose[:3, :3], obj.pose[:3, 3]))
        return "always" if touch else "never"
    if axes is None or obj.kind not in ("plane", "box"):
        return ""
    if obj.kind == "plane":
        normals, offsets, which = np.asarray(obj.params[:3], float)[None], [float(obj.params[3])], [None]
    else:  # the six faces: outward normal n, the box inside n . x <= offset
        R, c, h = obj.pose[:3, :3], obj.pose[:3, 3], np.asarray(obj.params, float) / 2.0
        normals = np.concatenate([R.T, -R.T])
        offsets = (normals @ c + np.concatenate([h, h])).tolist()
        which = [0, 1, 2, 0, 1, 2]
    # the angle of each axis from each normal: asin |a x n| (unit vectors)
    angles = np.arcsin(np.sqrt(np.clip(1.0 - (axes @ normals.T) ** 2, 0.0, 1.0)))
    for f in np.flatnonzero(angles.max(axis=0) <= GROUND_TILT).tolist():
        n, d, axis, own = normals[f], offsets[f], which[f], angles[:, f]
        tilt, slack = [], 0.0
        for i, e0 in enumerate(own.tolist()):
            e = e0 + 2.0 * sum(tilt)
            tilt.append(e)
            slack += 2.0 * math.sin(min(e, math.pi / 2)) * reach[i]
        if max(tilt) > GROUND_TILT:
            continue
        if not _collide(go.geometry, Mg, coal.Halfspace(n, d + slack), pin.SE3.Identity()):
            return "never"  # always beyond the plane (of the face)
        if not _collide(go.geometry, Mg, coal.Halfspace(n, d - slack), pin.SE3.Identity()):
            continue
        if axis is None:
            return "always"
        if float(np.min(world @ n)) - slack < float(n @ c) - h[axis]:  # may reach under the opposite face
            continue
        top = data.oMi[chain[0]].translation  # fixed: the first joint's parent is the base
        if all(abs(float(R[:, i] @ (top - c))) + reach[0] <= h[i] for i in range(3) if i != axis):
            return "always"
    return ""


class CollisionChecker:
    """Collision queries of ``arm`` in ``scene`` (exact with coal; fast with the sphere model).

    Args:
        arm: The arm (``Arm``: its Pinocchio model and URDF).
        scene: The obstacles (default: none, self-collisions only).
        inflate: Growth (m) of the spheres of :attr:`spheres` (the planner's clearance).
        backend: Backend of the sphere checker (``"auto"``, ``"numba"``, ``"numpy"``).
        strict: Check every contact, also those that hold in every configuration (the ground).
        allow: ``(link, object)`` contacts that are no collision (besides each object's ``allow``).

    Raises:
        CollisionInputError: A bad scene, or an ``allow`` (of an object or of the checker) that
            names no link of the arm or no object of the scene (the message lists the known names).

    Attributes:
        geometry_model, geometry_data: The Pinocchio ``GeometryModel`` (arm and scene) and its data.
        spheres: The :class:`~arm5_pin.collision.spheres.SphereChecker` on the same pairs.
        names: For each geometry object, the link or scene object it belongs to.
        ground: The ``(object, link)`` contacts allowed because they hold in every configuration.

    The checker holds a snapshot of ``scene`` (its proofs, trees and sphere model are built for
    it): objects added to or moved in the scene afterwards are seen by a new checker only.
    """

    def __init__(
        self,
        arm,
        scene: Scene | None = None,
        inflate: float = PLANNING_INFLATE,
        backend: Backend = "auto",
        *,
        strict: bool = False,
        allow: Sequence[tuple[str, str]] = (),
    ):
        if scene is not None and not isinstance(scene, Scene):
            raise CollisionInputError("scene", f"expected a Scene or None, got {type(scene).__name__}")
        if not isinstance(strict, bool):
            raise CollisionInputError("strict", f"expected True or False, got {strict!r}")
        self.arm = arm
        self.scene = Scene()  # a snapshot: the objects as they are now
        for obj in scene if scene is not None else ():
            self.scene._add(obj)
        self.strict = strict
        self.nq = arm.model.nq
        self.model = arm.model
        self.data = arm.model.createData()
        gm = arm_geometry(arm)
        self.collision_data = collision_data(arm)
        n_arm = gm.ngeoms
        self.names: list[str] = [link_of(arm, go) for go in gm.geometryObjects]
        allowed = self._allowed(allow)
        self_pairs = self.collision_data.checked_pairs(arm, gm)
        for obj in self.scene:
            placement = pin.SE3(obj.pose[:3, :3], obj.pose[:3, 3])
            gm.addGeometryObject(pin.GeometryObject(obj.name, 0, 0, placement, obj.geometry))
            self.names.append(obj.name)
        ref = self.model.createData()
        pin.forwardKinematics(self.model, ref, pin.neutral(self.model))
        scene_pairs, ground, never = [], [], set()
        chains = [_chain(self.model, ref, go) for go in list(gm.geometryObjects)[:n_arm]]
        for k, obj in enumerate(self.scene):
            for g in range(n_arm):
                go = gm.geometryObjects[g]
                if (self.names[g], obj.name) in allowed:
                    continue
                rest = _resting(self.model, ref, go, obj, chains[g])
                if rest == "always" and not strict:
                    ground.append((g, k))
                elif rest != "never":  # a pair that never touches (a proof, as for the ground) is left out
                    scene_pairs.append((g, k))
                else:
                    never.add((g, k))
        #: The contacts allowed because they hold in every configuration: ``(object, link)`` names.
        self.ground: list[tuple[str, str]] = sorted({(self.scene.names[k], self.names[g]) for g, k in ground})
        if self.ground:
            log.info(
                "allowed, touching in every configuration (strict=True checks them): %s",
                ", ".join(f"{o} / {link}" for o, link in self.ground),
            )
        for a, b in self_pairs:
            gm.addCollisionPair(pin.CollisionPair(a, b))
        for g, k in scene_pairs:
            gm.addCollisionPair(pin.CollisionPair(g, n_arm + k))
        self.geometry_model = gm
        self.geometry_data = pin.GeometryData(gm)
        self.n_self_pairs = len(self_pairs)
        self.n_scene_pairs = len(scene_pairs)
        self._pair_index = [(p.first, p.second) for p in gm.collisionPairs]
        self._broad_phase(n_arm, self_pairs, scene_pairs, never)
        # the sphere model on the same pairs; shapes fixed to the base become exact obstacles
        obstacles = [self._obstacle(obj) for obj in self.scene]
        fixed_obstacle: dict[int, int] = {}
        sphere_self, sphere_scene = [], [(g, k) for g, k in scene_pairs]
        for a, b in self_pairs:
            fa, fb = gm.geometryObjects[a].parentJoint == 0, gm.geometryObjects[b].parentJoint == 0
            fixed_g = a if fa else b if fb else None
            shape = self._fixed_obstacle(gm.geometryObjects[fixed_g]) if fixed_g is not None else None
            if shape is None:
                sphere_self.append((a, b))
                continue
            if fixed_g not in fixed_obstacle:
                fixed_obstacle[fixed_g] = len(obstacles)
                obstacles.append(shape)
            sphere_scene.append((b if fixed_g == a else a, fixed_obstacle[fixed_g]))
        used = sorted({g for pair in sphere_self for g in pair} | {g for g, _ in sphere_scene})
        where = {g: i for i, g in enumerate(used)}
        groups = []
        for g in used:
            go = gm.geometryObjects[g]
            c, r = self.collision_data.spheres[go.name]
            groups.append((go.parentJoint, c, r))
        self.spheres = SphereChecker(
            arm,
            groups,
            [(where[a], where[b]) for a, b in sphere_self],
            obstacles,
            [(where[g], k) for g, k in sphere_scene],
            inflate=v.nonnegative(inflate, "inflate", error=CollisionInputError, unit="m"),
            backend=backend,
        )

    @staticmethod
    def _fixed_obstacle(go) -> tuple[int, np.ndarray, tuple[float, ...]] | None:
        """A shape fixed to the base as an exact obstacle of the sphere check (None: keep its spheres)."""
        import coal

        T, geom = go.placement.homogeneous, go.geometry
        if isinstance(geom, coal.Box):
            return BOX, T, tuple(float(x) for x in geom.halfSide)
        if isinstance(geom, coal.Cylinder):
            return CYLINDER, T, (float(geom.radius), float(geom.halfLength))
        if isinstance(geom, coal.Sphere):
            return SPHERE, T, (float(geom.radius),)
        return None

    @staticmethod
    def _obstacle(obj) -> tuple[int, np.ndarray, tuple[float, ...]]:
        if obj.kind == "plane":
            return PLANE, np.eye(4), obj.params
        if obj.kind == "box":
            return BOX, obj.pose, tuple(x / 2 for x in obj.params)
        if obj.kind == "mesh":  # the box around its hull
            return BOX, obj.box_pose(), tuple(x / 2 for x in obj.params)
        if obj.kind == "cylinder":
            return CYLINDER, obj.pose, (obj.params[0], obj.params[1] / 2)
        return SPHERE, obj.pose, obj.params

    def _allowed(self, allow: Sequence[tuple[str, str]]) -> set[tuple[str, str]]:
        """The (link, object) contacts the scene's ``allow`` lists and ``allow`` name, checked by name."""
        links = [f.name for f in self.model.frames if f.type == pin.FrameType.BODY]
        objects = self.scene.names
        out = set()
        for obj in self.scene:
            for link in obj.allow:
                if link not in links:
                    raise CollisionInputError(
                        f"{obj.name}.allow", f"the arm has no link named {link!r} (links: {', '.join(links)})"
                    )
                out.add((link, obj.name))
        if isinstance(allow, str | bytes):
            raise CollisionInputError("allow", f"expected (link, object) pairs, got {allow!r}")
        for k, pair in enumerate(allow):
            if isinstance(pair, str | bytes) or len(pair) != 2:
                raise CollisionInputError(f"allow[{k}]", f"expected a (link, object) pair, got {pair!r}")
            link, name = pair
            if link not in links and link in objects and name in links:
                link, name = name, link  # (object, link) works too
            if link not in links:
                raise CollisionInputError(
                    f"allow[{k}]", f"the arm has no link named {link!r} (links: {', '.join(links)})"
                )
            if name not in objects:
                raise CollisionInputError(
                    f"allow[{k}]", f"no scene object named {name!r} (objects: {', '.join(objects) or 'none'})"
                )
            out.add((link, name))
        return out

    def _broad_phase(self, n_arm: int, self_pairs, scene_pairs, never: set[tuple[int, int]]) -> None:
        """The exact check's broad phase (:meth:`in_collision`): the scene's objects in one static
        bounding-volume tree (coal's ``DynamicAABBTreeCollisionManager``, built once), the arm's
        moving shapes in another (Pinocchio's broad-phase manager over them, updated per
        configuration), collided tree against tree in one call; coal tests exactly only the shapes
        whose boxes overlap, so the cost grows with the objects near the arm, not with the scene.

        An object goes into the tree when every moving shape is checked against it (or can never
        touch it, :func:`_resting`); planes (unbounded), objects with allowed contacts, and objects
        a shape fixed to the base touches (``strict``) stay in the pair loop with exactly their pairs,
        as do all objects of a scene with fewer than :data:`BROAD_PHASE_MIN`. The answer is that of
        the full pair loop (tested against it).
        """
        import coal

        gm = self.geometry_model
        moving = [g for g in range(n_arm) if gm.geometryObjects[g].parentJoint > 0]
        paired: dict[int, set[int]] = {}
        for g, k in scene_pairs:
            paired.setdefault(k, set()).add(g)
        tree = [
            k
            for k, obj in enumerate(self.scene)
            if obj.kind != "plane"
            and all(g in paired.get(k, ()) or (g, k) in never for g in moving)
            and all(gm.geometryObjects[g].parentJoint > 0 for g in paired.get(k, ()))
        ]
        if len(tree) < BROAD_PHASE_MIN or not moving:
            tree = []
        self._tree_objects = [self.scene.names[k] for k in tree]
        if not tree:
            self._fast = None
            return
        in_tree = set(tree)
        loop = pin.GeometryModel()  # the arm and the other objects, with their pairs
        for g in range(n_arm):
            loop.addGeometryObject(gm.geometryObjects[g])
        where = {}
        for k in range(len(self.scene)):
            if k not in in_tree:
                where[k] = loop.addGeometryObject(gm.geometryObjects[n_arm + k])
        for a, b in self_pairs:
            loop.addCollisionPair(pin.CollisionPair(a, b))
        for g, k in scene_pairs:
            if k not in in_tree:
                loop.addCollisionPair(pin.CollisionPair(g, where[k]))
        arm = pin.GeometryModel()  # the moving shapes, for the tree of the arm
        for g in moving:
            arm.addGeometryObject(gm.geometryObjects[g])
        arm_data = pin.GeometryData(arm)
        manager = pin.BroadPhaseManager_DynamicAABBTreeCollisionManager(self.model, arm, arm_data)
        objects = coal.DynamicAABBTreeCollisionManager()
        held = []
        for k in tree:
            go = gm.geometryObjects[n_arm + k]
            o = coal.CollisionObject(go.geometry, coal.Transform3s(go.placement.rotation, go.placement.translation))
            o.computeAABB()
            objects.registerObject(o)
            held.append(o)
        objects.setup()
        # everything the managers point to is kept here, for as long as they live
        self._fast = (loop, pin.GeometryData(loop), arm, arm_data, manager, manager.getManager(), objects, held)
        self._callback = coal.CollisionCallBackDefault()

    def _hit_fast(self, q: np.ndarray) -> bool:
        """Whether ``q`` (float64 ``(n,)``) collides: the pair loop, then the tree of the scene."""
        loop, loop_data, arm, arm_data, manager, arm_tree, objects, _ = self._fast
        model, data = self.model, self.data
        if pin.computeCollisions(model, data, loop, loop_data, q, True):
            return True
        pin.updateGeometryPlacements(model, data, arm, arm_data)
        manager.update(False)
        cb = self._callback
        cb.data.clear()
        arm_tree.collide(objects, cb)
        return bool(cb.data.result.isCollision())

    # -- helpers -----------------------------------------------------------------------
    def _q(self, q: object) -> np.ndarray:
        if type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (self.nq,):  # one configuration
            if all(map(math.isfinite, q.tolist())):
                return q
        return v.batch(q, "q", self.nq, error=CollisionInputError)

    def _contact(self, a: int, b: int, distance: float = float("nan")) -> Contact:
        gm = self.geometry_model
        return Contact(self.names[a], self.names[b], gm.geometryObjects[a].name, gm.geometryObjects[b].name, distance)

    @property
    def pairs(self) -> list[tuple[str, str]]:
        """The checked pairs, as geometry-object names."""
        gm = self.geometry_model
        return [(gm.geometryObjects[a].name, gm.geometryObjects[b].name) for a, b in self._pair_index]

    # -- exact queries -----------------------------------------------------------------
    def in_collision(self, q: object) -> bool | np.ndarray:
        """Exact check: ``(n,)`` -> bool; ``(..., n)`` -> bool array (stops at the first colliding pair)."""
        Q = self._q(q)
        model, data, gm, gd = self.model, self.data, self.geometry_model, self.geometry_data
        if self._fast is not None:
            if Q.ndim == 1:
                return self._hit_fast(Q)
            flat = Q.reshape(-1, self.nq)
            return np.fromiter((self._hit_fast(qk) for qk in flat), bool, len(flat)).reshape(Q.shape[:-1])
        if Q.ndim == 1:
            return bool(pin.computeCollisions(model, data, gm, gd, Q, True))
        flat = Q.reshape(-1, self.nq)
        out = np.fromiter((pin.computeCollisions(model, data, gm, gd, qk, True) for qk in flat), bool, len(flat))
        return out.reshape(Q.shape[:-1])

    def check(self, q: object) -> CollisionReport | np.ndarray:
        """Every colliding pair at ``q``: a :class:`CollisionReport` (an object array of them for ``(..., n)``)."""
        Q = self._q(q)
        if Q.ndim > 1:
            flat = Q.reshape(-1, self.nq)
            out = np.empty(len(flat), dtype=object)
            for k, qk in enumerate(flat):
                out[k] = self.check(qk)
            return out.reshape(Q.shape[:-1])
        pin.computeCollisions(self.model, self.data, self.geometry_model, self.geometry_data, Q, False)
        contacts = []
        for k, res in enumerate(self.geometry_data.collisionResults):
            if res.isCollision():
                a, b = self._pair_index[k]
                depth = -res.getContact(0).penetration_depth if res.numContacts() else float("nan")
                contacts.append(self._contact(a, b, -abs(depth) if depth == depth else depth))
        return CollisionReport(in_collision=bool(contacts), contacts=contacts)

    def distance(self, q: object) -> DistanceReport | tuple[np.ndarray, np.ndarray]:
        """Minimum distance (m) over the checked pairs and the closest pair.

        ``(n,)`` -> :class:`DistanceReport`; ``(..., n)`` -> ``(distances (...), closest pair
        index (...))`` (indices into :attr:`pairs`). Negative when shapes overlap (coal's
        estimate of the depth).
        """
        Q = self._q(q)
        model, data, gm, gd = self.model, self.data, self.geometry_model, self.geometry_data
        if not self._pair_index:
            if Q.ndim == 1:
                return DistanceReport(distance=float("inf"), closest=None)
            return np.full(Q.shape[:-1], np.inf), np.full(Q.shape[:-1], -1)
        if Q.ndim == 1:
            k = pin.computeDistances(model, data, gm, gd, Q)
            d = gd.distanceResults[k].min_distance
            a, b = self._pair_index[k]
            return DistanceReport(distance=float(d), closest=self._contact(a, b, float(d)))
        flat = Q.reshape(-1, self.nq)
        dist = np.empty(len(flat))
        idx = np.empty(len(flat), dtype=np.int64)
        for i, qk in enumerate(flat):
            k = pin.computeDistances(model, data, gm, gd, qk)
            idx[i], dist[i] = k, gd.distanceResults[k].min_distance
        return dist.reshape(Q.shape[:-1]), idx.reshape(Q.shape[:-1])

    def clearance(self, q: np.ndarray) -> float:
        """Minimum distance (m) at one configuration ``(n,)`` float64 (the fast path of :meth:`distance`).

        Every checked pair is measured (coal's broad-phase distance, shape by shape or tree against
        tree, missed nearer pairs on UR5's meshes and on rotated boxes here, so it is not used).
        """
        if not self._pair_index:
            return float("inf")
        k = pin.computeDistances(self.model, self.data, self.geometry_model, self.geometry_data, q)
        return float(self.geometry_data.distanceResults[k].min_distance)

    # -- motions -----------------------------------------------------------------------
    @renamed(tolerance="tol")
    def check_motion(self, motion: object, tol: float | None = None) -> MotionReport:
        """:func:`~arm5_pin.collision.check_motion` of a trajectory or ``(K, n)`` path in this checker
        (``tol``: the clearance in m that counts as contact, ``tolerance`` its deprecated name)."""
        return check_motion(motion, self, TOLERANCE if tol is None else tol)

    def require_free(self, motion: object, what: str = "motion") -> MotionReport:
        """Check ``motion`` continuously; raise :class:`~arm5_pin.exceptions.CollisionError` if it collides.

        Returns the :class:`~arm5_pin.collision.motion.MotionReport` of a free motion. The
        error's message names the time (s, or the path parameter of a joint path) and the pair.
        """
        report = self.check_motion(motion)
        if not report.success:
            at = "at t = %.4f s" if hasattr(motion, "duration") else "at path parameter %.4f"
            raise CollisionError(f"{what} collides: {report.contact} {at % report.time}", report)
        return report

    def __repr__(self) -> str:
        pairs = f"{self.n_self_pairs} self + {self.n_scene_pairs} scene pairs"
        return f"CollisionChecker({self.arm!r}, {self.scene!r}, {pairs})"
