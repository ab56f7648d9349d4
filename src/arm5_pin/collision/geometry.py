"""The arm's collision geometry: coal shapes from the URDF, a covering sphere model, self-collision pairs.

* :func:`arm_geometry` -- a ``pinocchio.GeometryModel`` from the URDF's ``<collision>`` elements;
  meshes become their convex hulls (coal), primitives stay primitives.
* :func:`make_spheres` -- a conservative sphere model: every collision shape is covered by
  spheres (a cylinder by spheres on its axis, ``spacing <= radius``, each of radius
  sqrt(r^2 + (s/2)^2), which contains the slab of the cylinder it stands for; a box by a grid of
  cells, each inside the sphere through its corners; a convex mesh by the box of its vertices).
* :func:`compute_pairs` -- the self-collision pairs, computed like MoveIt's setup assistant:
  random configurations within the limits are checked with coal, and the pairs that are
  adjacent (shapes of links joined by a joint), always in collision (in at least
  :data:`ALWAYS_FRACTION` of the samples, MoveIt's default) or never in collision are disabled.
* :class:`CollisionData` -- both, stored as TOML next to the arm's description
  (``<description>.collision.toml``), with how they were made, a fingerprint of the geometry
  they belong to, and hand overrides (``[overrides] enable/disable``) that regeneration keeps.

Example:
    >>> from arm5_pin import Arm
    >>> arm = Arm.default()
    >>> gm = arm_geometry(arm)
    >>> gm.geometryObjects[0].name, link_of(arm, gm.geometryObjects[0])
    ('base_link_0', 'base_link')
    >>> data = collision_data(arm)
    >>> data.samples >= 10000 and len(data.enabled) > 0
    True
"""

from __future__ import annotations

import hashlib
import logging
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

from .errors import CollisionDataError

log = logging.getLogger(__name__)

#: Largest distance (m) between the centres of the spheres that cover one shape, as a fraction
#: of the shape's radius (cylinders) or an absolute cell size (boxes, meshes).
SPACING_FRACTION = 1.0
BOX_CELL = 0.03
#: Spheres are grown by this much (m) so that rounding never makes them smaller than the shape.
SPHERE_PAD = 1e-6
#: Default number of random configurations for :func:`compute_pairs`.
PAIR_SAMPLES = 20000
#: A pair in collision in at least this fraction of the samples counts as always in collision
#: (MoveIt's setup assistant uses the same default: shapes that meet at a joint, where the
#: exact test may miss a few deep overlaps).
ALWAYS_FRACTION = 0.95


def arm_geometry(arm, package_dirs: list[str] | None = None) -> pin.GeometryModel:
    """The collision ``GeometryModel`` of ``arm`` (its URDF's ``<collision>`` elements).

    Mesh shapes are replaced by their convex hulls (coal), so every shape is convex: a
    primitive (box, cylinder, sphere, capsule) or a ``coal.Convex``.
    """
    kwargs = {} if package_dirs is None else {"package_dirs": package_dirs}
    gm = pin.buildGeomFromUrdfString(arm.model, arm.urdf, pin.GeometryType.COLLISION, **kwargs)
    for go in gm.geometryObjects:
        geom = go.geometry
        if isinstance(geom, coal.BVHModelBase):
            geom.buildConvexRepresentation(False)
            go.geometry = geom.convex
    return gm


def link_of(arm, go: pin.GeometryObject) -> str:
    """Name of the link (frame) a geometry object belongs to."""
    return arm.model.frames[go.parentFrame].name


def _box_cover(half: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    counts = np.maximum(1, np.ceil(2.0 * half / cell).astype(int))
    step = 2.0 * half / counts
    axes = [-h + s * (np.arange(k) + 0.5) for h, s, k in zip(half, step, counts, strict=True)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    radius = 0.5 * float(np.linalg.norm(step))
    return centres, np.full(len(centres), radius)


def _segment_cover(radius: float, half_length: float, fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Spheres on the z axis covering a cylinder of ``radius`` and half length ``half_length``."""
    length = 2.0 * half_length
    k = max(1, math.ceil(length / (fraction * radius)))
    s = length / k
    z = -half_length + s * (np.arange(k) + 0.5)
    centres = np.column_stack([np.zeros(k), np.zeros(k), z])
    return centres, np.full(k, math.hypot(radius, s / 2.0))


def _touching_hull(hull: coal.ConvexBase, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Which spheres meet the convex ``hull`` (coal's exact test, each grown by 0.1 mm for its tolerance).

    Every point of the hull lies in one cell of the grid, inside that cell's sphere, so the spheres
    that meet the hull still cover it."""
    request, identity = coal.CollisionRequest(), coal.Transform3s()
    keep = np.zeros(len(centres), dtype=bool)
    for k, (c, r) in enumerate(zip(centres, radii, strict=True)):
        result = coal.CollisionResult()
        place = coal.Transform3s(np.eye(3), np.asarray(c, dtype=float))
        keep[k] = coal.collide(coal.Sphere(float(r) + 1e-4), place, hull, identity, request, result) > 0
    return keep


def shape_spheres(geom: coal.CollisionGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Centres ``(k, 3)`` (in the shape's frame, m) and radii ``(k,)`` of spheres that cover ``geom``."""
    if isinstance(geom, coal.Sphere):
        c, r = np.zeros((1, 3)), np.array([geom.radius])
    elif isinstance(geom, coal.Cylinder):
        c, r = _segment_cover(geom.radius, geom.halfLength, SPACING_FRACTION)
    elif isinstance(geom, coal.Capsule):
        c, r = _segment_cover(geom.radius, geom.halfLength + geom.radius, SPACING_FRACTION)
    elif isinstance(geom, coal.Box):
        c, r = _box_cover(np.asarray(geom.halfSide, dtype=float), BOX_CELL)
    elif isinstance(geom, coal.ConvexBase):
        pts = np.asarray(geom.points(), dtype=float).reshape(-1, 3)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        c, r = _box_cover(np.maximum((hi - lo) / 2.0, 1e-9), BOX_CELL)
        c = c + (lo + hi) / 2.0
        keep = _touching_hull(geom, c, r)  # the cells the hull passes through still cover it
        c, r = c[keep], r[keep]
    else:
        raise CollisionDataError(f"no sphere cover for a {type(geom).__name__} shape")
    return c, r + SPHERE_PAD


def _shape_key(geom: coal.CollisionGeometry) -> list[float]:
    if isinstance(geom, coal.Sphere):
        return [geom.radius]
    if isinstance(geom, coal.Cylinder | coal.Capsule):
        return [geom.radius, geom.halfLength]
    if isinstance(geom, coal.Box):
        return list(np.asarray(geom.halfSide, dtype=float))
    if isinstance(geom, coal.ConvexBase):
        return list(np.asarray(geom.points(), dtype=float).ravel()[:30])
    return [0.0]


def fingerprint(arm, gm: pin.GeometryModel) -> str:
    """A hash of everything the sphere model and the pairs depend on: joints, limits and shapes."""
    h = hashlib.sha256()
    for j in range(1, arm.model.njoints):
        h.update(np.round(arm.model.jointPlacements[j].homogeneous, 9).tobytes())
        h.update(arm.model.joints[j].shortname().encode())
    h.update(np.round(np.concatenate([arm.lower, arm.upper]), 9).tobytes())
    for go in gm.geometryObjects:
        h.update(go.name.encode())
        h.update(str(go.parentJoint).encode())
        h.update(np.round(go.placement.homogeneous, 9).tobytes())
        h.update(type(go.geometry).__name__.encode())
        h.update(np.round(np.asarray(_shape_key(go.geometry)), 9).tobytes())
    return h.hexdigest()[:16]


@dataclass
class CollisionData:
    """The sphere model and the self-collision pairs of one arm.

    Attributes:
        spheres: For each geometry object's name: ``(centres (k, 3), radii (k,))`` in the frame
            of its parent joint (m).
        enabled: Self pairs that are checked, as geometry-object names.
        disabled: Self pairs that are not checked, each with its reason (``"adjacent"``,
            ``"always"``, ``"never"``, ``"by hand"``).
        samples: Random configurations the pairs were computed from; seed: their seed.
        fingerprint: :func:`fingerprint` of the geometry they belong to.
        overrides_enable, overrides_disable: Hand overrides (link or geometry names).
    """

    spheres: dict[str, tuple[np.ndarray, np.ndarray]]
    enabled: list[tuple[str, str]]
    disabled: list[tuple[str, str, str]]
    samples: int
    seed: int
    fingerprint: str
    overrides_enable: list[tuple[str, str]] = field(default_factory=list)
    overrides_disable: list[tuple[str, str]] = field(default_factory=list)

    # -- TOML --------------------------------------------------------------------------
    def to_toml(self) -> str:
        """The data as TOML text (deterministic)."""

        def f(x: float) -> str:
            return repr(round(float(x), 9)) if x != 0 else "0.0"

        lines = [
            "# Collision data of an arm, generated by arm5_pin.collision.geometry (do not edit",
            "# the generated parts; edit [overrides] by hand: regeneration keeps them).",
            "#",
            "# [spheres]: every <collision> shape of the URDF covered by spheres (centres in the",
            "# frame of the shape's joint, m): cylinders by spheres on the axis, spacing <= radius,",
            "# radius sqrt(r^2 + (s/2)^2); boxes and convex meshes by a grid of cells of at most",
            f"# {BOX_CELL} m, each inside the sphere through its corners; all grown by {SPHERE_PAD} m.",
            "#",
            "# [pairs]: like MoveIt's setup assistant: random configurations within the joint limits",
            "# were checked with coal; pairs of shapes on adjacent links, or in collision in at least",
            f"# {ALWAYS_FRACTION:.0%} of the samples (always), or in none (never), are disabled; the rest",
            "# are checked.",
            "",
            f'fingerprint = "{self.fingerprint}"',
            "",
            "[pairs]",
            f"samples = {self.samples}",
            f"seed = {self.seed}",
            "enabled = [",
            *[f'  ["{a}", "{b}"],' for a, b in self.enabled],
            "]",
            "disabled = [",
            *[f'  ["{a}", "{b}", "{why}"],' for a, b, why in self.disabled],
            "]",
            "",
            "[overrides]",
            "# pairs (link or geometry names) to check although computed as disabled, or to skip",
            "enable = [" + ", ".join(f'["{a}", "{b}"]' for a, b in self.overrides_enable) + "]",
            "disable = [" + ", ".join(f'["{a}", "{b}"]' for a, b in self.overrides_disable) + "]",
            "",
        ]
        for name, (c, r) in self.spheres.items():
            lines.append("[[spheres]]")
            lines.append(f'geometry = "{name}"')
            lines.append("centres_m = [" + ", ".join("[" + ", ".join(f(x) for x in row) + "]" for row in c) + "]")
            lines.append("radii_m = [" + ", ".join(f(x) for x in r) + "]")
            lines.append("")
        return "\n".join(lines)

    @classmethod
    def from_toml(cls, text: str, source: str = "<text>") -> CollisionData:
        """Parse :meth:`to_toml` text.

        Raises:
            CollisionDataError: Not valid TOML or a key is missing (the message names it).
        """
        import tomllib

        try:
            d = tomllib.loads(text)
            spheres = {
                s["geometry"]: (
                    np.asarray(s["centres_m"], dtype=float).reshape(-1, 3),
                    np.asarray(s["radii_m"], dtype=float),
                )
                for s in d.get("spheres", [])
            }
            pairs = d["pairs"]
            ov = d.get("overrides", {})
            return cls(
                spheres=spheres,
                enabled=[tuple(p) for p in pairs["enabled"]],
                disabled=[tuple(p) for p in pairs["disabled"]],
                samples=int(pairs["samples"]),
                seed=int(pairs["seed"]),
                fingerprint=str(d["fingerprint"]),
                overrides_enable=[tuple(p) for p in ov.get("enable", [])],
                overrides_disable=[tuple(p) for p in ov.get("disable", [])],
            )
        except (tomllib.TOMLDecodeError, KeyError, TypeError, ValueError) as exc:
            raise CollisionDataError(f"{source}: not a collision data file ({exc!r})") from exc

    def checked_pairs(self, arm, gm: pin.GeometryModel) -> list[tuple[int, int]]:
        """Indices of the self pairs to check: the enabled ones with the hand overrides applied."""
        index = {go.name: k for k, go in enumerate(gm.geometryObjects)}
        links = {go.name: link_of(arm, go) for go in gm.geometryObjects}

        def match(a: str, b: str, rule: tuple[str, str]) -> bool:
            x, y = rule
            return ((a == x or links[a] == x) and (b == y or links[b] == y)) or (
                (a == y or links[a] == y) and (b == x or links[b] == x)
            )

        out = set()
        for a, b in self.enabled:
            if not any(match(a, b, r) for r in self.overrides_disable):
                out.add((index[a], index[b]))
        for a, b, _ in self.disabled:
            if any(match(a, b, r) for r in self.overrides_enable):
                out.add((index[a], index[b]))
        return sorted(out)


def make_spheres(gm: pin.GeometryModel) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The covering spheres of every geometry object, in the frame of its parent joint (m)."""
    out = {}
    for go in gm.geometryObjects:
        c, r = shape_spheres(go.geometry)
        M = go.placement
        out[go.name] = (c @ M.rotation.T + M.translation, r)
    return out


def compute_pairs(
    arm, gm: pin.GeometryModel, samples: int = PAIR_SAMPLES, seed: int = 0
) -> tuple[list[tuple[str, str]], list[tuple[str, str, str]]]:
    """Enabled and disabled self pairs from ``samples`` random configurations (see the module docstring)."""
    model = arm.model
    objs = list(gm.geometryObjects)
    candidates, disabled = [], []
    for i in range(len(objs)):
        for j in range(i + 1, len(objs)):
            a, b = objs[i], objs[j]
            ja, jb = a.parentJoint, b.parentJoint
            if ja == jb:
                continue  # the same link: never a pair
            if model.parents[ja] == jb or model.parents[jb] == ja:
                disabled.append((a.name, b.name, "adjacent"))
            else:
                candidates.append((i, j))
    work = pin.GeometryModel()
    for go in objs:
        work.addGeometryObject(go)
    for i, j in candidates:
        work.addCollisionPair(pin.CollisionPair(i, j))
    wd = pin.GeometryData(work)
    data = model.createData()
    rng = np.random.default_rng(seed)
    Q = rng.uniform(arm.lower, arm.upper, size=(samples, arm.nq))
    hits = np.zeros(len(candidates), dtype=np.int64)
    for q in Q:
        pin.computeCollisions(model, data, work, wd, q, False)
        hits += np.fromiter((r.isCollision() for r in wd.collisionResults), dtype=bool, count=len(candidates))
    enabled = []
    for (i, j), k in zip(candidates, hits, strict=True):
        a, b = objs[i].name, objs[j].name
        if k == 0:
            disabled.append((a, b, "never"))
        elif k >= ALWAYS_FRACTION * samples:
            disabled.append((a, b, "always"))
        else:
            enabled.append((a, b))
    log.info("self pairs from %d samples: %d enabled, %d disabled", samples, len(enabled), len(disabled))
    return enabled, disabled


def generate(arm, samples: int = PAIR_SAMPLES, seed: int = 0, keep: CollisionData | None = None) -> CollisionData:
    """Compute the sphere model and the pairs of ``arm`` (hand overrides taken from ``keep``)."""
    gm = arm_geometry(arm)
    enabled, disabled = compute_pairs(arm, gm, samples, seed)
    return CollisionData(
        spheres=make_spheres(gm),
        enabled=enabled,
        disabled=disabled,
        samples=samples,
        seed=seed,
        fingerprint=fingerprint(arm, gm),
        overrides_enable=list(keep.overrides_enable) if keep else [],
        overrides_disable=list(keep.overrides_disable) if keep else [],
    )


def data_path(arm) -> Path | None:
    """Where the collision data of ``arm`` is stored: ``<description stem>.collision.toml`` beside it."""
    source = getattr(arm.params, "source", None)
    if not source:
        return None
    if source.startswith("arm5_pin/"):  # a description shipped with the package
        rel = Path(source).relative_to("arm5_pin")
        return Path(str(resources.files("arm5_pin").joinpath(str(rel.with_suffix(".collision.toml")))))
    return Path(source).with_suffix(".collision.toml")


_CACHE: dict[str, CollisionData] = {}


def collision_data(arm) -> CollisionData:
    """The stored collision data of ``arm`` if it matches its geometry, else freshly computed (logged)."""
    gm = arm_geometry(arm)
    fp = fingerprint(arm, gm)
    if fp in _CACHE:
        return _CACHE[fp]
    path = data_path(arm)
    stored = None
    if path is not None and path.is_file():
        stored = CollisionData.from_toml(path.read_text("utf-8"), str(path))
        if stored.fingerprint != fp:
            log.warning(
                "%s belongs to other geometry (fingerprint %s, not %s): recomputing", path, stored.fingerprint, fp
            )
            stored = generate(arm, keep=stored)
    else:
        log.info("no stored collision data for %r: computing spheres and pairs", arm)
        stored = generate(arm)
    _CACHE[fp] = stored
    return stored


def write_collision_data(arm, path: str | Path | None = None, samples: int = PAIR_SAMPLES, seed: int = 0) -> Path:
    """Regenerate and store the collision data of ``arm`` (keeps the file's hand overrides)."""
    path = Path(path) if path is not None else data_path(arm)
    if path is None:
        raise CollisionDataError("the arm has no description file: give a path")
    keep = CollisionData.from_toml(path.read_text("utf-8"), str(path)) if path.is_file() else None
    data = generate(arm, samples, seed, keep)
    path.write_text(data.to_toml(), "utf-8")
    _CACHE.pop(data.fingerprint, None)
    return path
