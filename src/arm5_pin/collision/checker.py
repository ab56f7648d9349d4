"""`CollisionChecker`: exact collision and distance queries (Pinocchio + coal) and the fast sphere check.

The exact check runs ``pinocchio.computeCollisions`` / ``computeDistances`` on one
``GeometryModel`` that holds the arm's collision shapes and the scene's objects, with these
pairs: the arm's self pairs (computed, see :mod:`.geometry`) and every shape of a moving link
against every scene object, less the contacts a scene object allows (``allow``). Shapes fixed to
the base are not paired with the scene (they cannot move); the checker logs a warning when one
of them touches an object that does not allow it.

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
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .. import _validate as v
from ..exceptions import CollisionError
from .errors import CollisionInputError
from .geometry import arm_geometry, collision_data, link_of
from .scene import Scene
from .spheres import BOX, CYLINDER, PLANE, SPHERE, Backend, SphereChecker

log = logging.getLogger(__name__)

#: Default growth (m) of the spheres for the planner's state and edge checks.
PLANNING_INFLATE = 0.005


@dataclass
class Contact:
    """One colliding (or closest) pair.

    Attributes:
        a, b: Names of the two things: a link (``link3``) or a scene object (``table``).
        geometry_a, geometry_b: The geometry objects (``link3_1``, ``table``).
        distance: Their distance (m), negative for penetration where coal tells it; NaN if unknown.
    """

    a: str
    b: str
    geometry_a: str
    geometry_b: str
    distance: float = float("nan")

    def __str__(self) -> str:
        return f"{self.a} / {self.b}"


@dataclass
class CollisionReport:
    """What :meth:`CollisionChecker.check` found at one configuration.

    Attributes:
        in_collision: Any pair in collision.
        contacts: The colliding pairs.
    """

    in_collision: bool
    contacts: list[Contact] = field(default_factory=list)

    @property
    def links(self) -> list[tuple[str, str]]:
        """The colliding pairs as (link or object, link or object) names."""
        return [(c.a, c.b) for c in self.contacts]

    def __str__(self) -> str:
        if not self.in_collision:
            return "free"
        return "in collision: " + ", ".join(sorted({str(c) for c in self.contacts}))


@dataclass
class DistanceReport:
    """What :meth:`CollisionChecker.distance` found: the minimum distance (m) and its pair."""

    distance: float
    closest: Contact | None


class CollisionChecker:
    """Collision queries of ``arm`` in ``scene`` (exact with coal; fast with the sphere model).

    Args:
        arm: The arm (``Arm``: its Pinocchio model and URDF).
        scene: The obstacles (default: none, self-collisions only).
        inflate: Growth (m) of the spheres of :attr:`spheres` (the planner's clearance).
        backend: Backend of the sphere checker (``"auto"``, ``"numba"``, ``"numpy"``).

    Attributes:
        geometry_model, geometry_data: The Pinocchio ``GeometryModel`` (arm and scene) and its data.
        spheres: The :class:`~arm5_pin.collision.spheres.SphereChecker` on the same pairs.
        names: For each geometry object, the link or scene object it belongs to.
    """

    def __init__(self, arm, scene: Scene | None = None, inflate: float = PLANNING_INFLATE, backend: Backend = "auto"):
        if scene is not None and not isinstance(scene, Scene):
            raise CollisionInputError("scene", f"expected a Scene or None, got {type(scene).__name__}")
        self.arm = arm
        self.scene = scene if scene is not None else Scene()
        self.nq = arm.model.nq
        self.model = arm.model
        self.data = arm.model.createData()
        gm = arm_geometry(arm)
        self.collision_data = collision_data(arm)
        n_arm = gm.ngeoms
        self.names: list[str] = [link_of(arm, go) for go in gm.geometryObjects]
        self_pairs = self.collision_data.checked_pairs(arm, gm)
        for obj in self.scene:
            placement = pin.SE3(obj.pose[:3, :3], obj.pose[:3, 3])
            gm.addGeometryObject(pin.GeometryObject(obj.name, 0, 0, placement, obj.geometry))
            self.names.append(obj.name)
        scene_pairs, fixed = [], []
        for k, obj in enumerate(self.scene):
            o = n_arm + k
            for g in range(n_arm):
                if self.names[g] in obj.allow:
                    continue
                if gm.geometryObjects[g].parentJoint == 0:
                    fixed.append((g, o))
                else:
                    scene_pairs.append((g, k))
        for a, b in self_pairs:
            gm.addCollisionPair(pin.CollisionPair(a, b))
        for g, k in scene_pairs:
            gm.addCollisionPair(pin.CollisionPair(g, n_arm + k))
        self.geometry_model = gm
        self.geometry_data = pin.GeometryData(gm)
        self.n_self_pairs = len(self_pairs)
        self.n_scene_pairs = len(scene_pairs)
        self._pair_index = [(p.first, p.second) for p in gm.collisionPairs]
        self._warn_fixed(fixed)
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

    def _warn_fixed(self, fixed: list[tuple[int, int]]) -> None:
        if not fixed:
            return
        import coal

        req = coal.CollisionRequest()
        gm = self.geometry_model
        for g, o in fixed:
            a, b = gm.geometryObjects[g], gm.geometryObjects[o]
            res = coal.CollisionResult()
            ta = coal.Transform3s(a.placement.rotation, a.placement.translation)
            tb = coal.Transform3s(b.placement.rotation, b.placement.translation)
            if coal.collide(a.geometry, ta, b.geometry, tb, req, res):
                log.warning("%s (fixed to the base) touches %s in every configuration", self.names[g], b.name)

    # -- helpers -----------------------------------------------------------------------
    def _q(self, q: object) -> np.ndarray:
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
        return CollisionReport(bool(contacts), contacts)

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
                return DistanceReport(float("inf"), None)
            return np.full(Q.shape[:-1], np.inf), np.full(Q.shape[:-1], -1)
        if Q.ndim == 1:
            k = pin.computeDistances(model, data, gm, gd, Q)
            d = gd.distanceResults[k].min_distance
            a, b = self._pair_index[k]
            return DistanceReport(float(d), self._contact(a, b, float(d)))
        flat = Q.reshape(-1, self.nq)
        dist = np.empty(len(flat))
        idx = np.empty(len(flat), dtype=np.int64)
        for i, qk in enumerate(flat):
            k = pin.computeDistances(model, data, gm, gd, qk)
            idx[i], dist[i] = k, gd.distanceResults[k].min_distance
        return dist.reshape(Q.shape[:-1]), idx.reshape(Q.shape[:-1])

    def clearance(self, q: np.ndarray) -> float:
        """Minimum distance (m) at one configuration (the fast path of :meth:`distance`)."""
        if not self._pair_index:
            return float("inf")
        k = pin.computeDistances(self.model, self.data, self.geometry_model, self.geometry_data, q)
        return float(self.geometry_data.distanceResults[k].min_distance)

    # -- motions -----------------------------------------------------------------------
    def check_motion(self, motion: object, tolerance: float | None = None):
        """:func:`~arm5_pin.collision.check_motion` of a trajectory or ``(K, n)`` path in this checker."""
        from .motion import TOLERANCE, check_motion

        return check_motion(motion, self, TOLERANCE if tolerance is None else tolerance)

    def require_free(self, motion: object, what: str = "motion"):
        """Check ``motion`` continuously; raise :class:`~arm5_pin.exceptions.CollisionError` if it collides.

        Returns the :class:`~arm5_pin.collision.motion.MotionReport` of a free motion. The
        error's message names the time (s, or the path parameter of a joint path) and the pair.
        """
        report = self.check_motion(motion)
        if not report.free:
            at = "at t = %.4f s" if hasattr(motion, "duration") else "at path parameter %.4f"
            raise CollisionError(f"{what} collides: {report.contact} {at % report.time}", report)
        return report

    def __repr__(self) -> str:
        pairs = f"{self.n_self_pairs} self + {self.n_scene_pairs} scene pairs"
        return f"CollisionChecker({self.arm!r}, {self.scene!r}, {pairs})"
