"""An arm's collision data: its sphere model and its self-collision pairs, made once and stored.

The parts, one module each:

* :mod:`.shapes` -- :func:`arm_geometry`: the exact geometry, a ``pinocchio.GeometryModel`` of
  the URDF's ``<collision>`` elements (meshes as coal BVH triangle models, primitives as
  primitives); :func:`~.shapes.convex_hull`: a mesh's real hull where a convex shape is wanted.
* :mod:`.cover` -- :func:`make_spheres`: balls that contain every point of every shape
  (primitives in volume, meshes on every point of every triangle, fitted to the surface).
* :mod:`.pairs` -- :func:`~.pairs.pair_matrix`: the self pairs, as MoveIt's setup assistant
  decides them (adjacent, always, never within a margin), and the SRDF's ``disable_collisions``.

:class:`CollisionData` holds both, with how they were made and a :func:`fingerprint` of the
geometry they belong to. :func:`collision_data` finds it, in this order: this process's memory;
the file beside the arm's description (``<description>.collision.toml``; the paper's arm ships
``arm5_pin/data/arm5.collision.toml``), when it belongs to the same geometry and cover method;
the user's cache (``$XDG_CACHE_HOME/arm5-pin/``, default ``~/.cache/arm5-pin/``, one file per
fingerprint, written after the first computation, so a second process does not recompute);
else it computes them (seconds to a minute for a mesh arm; progress is logged).

**What the checker gets** (the formats :class:`~.checker.CollisionChecker` reads; stable):

* ``CollisionData.spheres``: ``{geometry-object name: (centres (k, 3), radii (k,))}``, the centres
  in the frame of the object's *parent joint* (``GeometryObject.parentJoint``, m), radii in m.
  The union of one object's balls contains the whole shape: a primitive's volume, every point of
  a mesh's triangles.
* ``CollisionData.enabled``: ``[(a, b)]`` geometry-object names of the self pairs to check;
  ``disabled``: ``[(a, b, reason)]`` with reason ``"adjacent"``, ``"always"``, ``"never"``,
  ``"srdf"``; ``fractions``: ``{(a, b): fraction of the samples in collision}`` (sampled pairs).
* :meth:`CollisionData.checked_pairs`: the enabled pairs as ``(index, index)`` into the
  ``GeometryModel`` of :func:`arm_geometry`, with the hand overrides applied.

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

import contextlib
import hashlib
import logging
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

try:
    import fcntl
except ImportError:  # no advisory file locks (Windows): processes may compute the same data at once
    fcntl = None

from .._deprecation import renamed
from .cover import BOX_CELL, COVER_METHOD, MESH_TOLERANCE, SPACING_FRACTION, SPHERE_PAD, make_spheres, shape_spheres
from .errors import CollisionDataError
from .pairs import ALWAYS_FRACTION, PAIR_MARGIN, PAIR_SAMPLES, pair_matrix
from .shapes import arm_geometry, is_mesh, link_of, mesh_arrays

__all__ = [
    "ALWAYS_FRACTION",
    "BOX_CELL",
    "MESH_TOLERANCE",
    "PAIR_MARGIN",
    "PAIR_SAMPLES",
    "SPACING_FRACTION",
    "SPHERE_PAD",
    "CollisionData",
    "arm_geometry",
    "cache_dir",
    "collision_data",
    "compute_pairs",
    "data_path",
    "fingerprint",
    "generate",
    "link_of",
    "make_spheres",
    "shape_spheres",
    "write_collision_data",
]

log = logging.getLogger(__name__)


def _shape_key(geom: coal.CollisionGeometry) -> list[float]:
    if isinstance(geom, coal.Sphere):
        return [geom.radius]
    if isinstance(geom, coal.Cylinder | coal.Capsule):
        return [geom.radius, geom.halfLength]
    if isinstance(geom, coal.Box):
        return list(np.asarray(geom.halfSide, dtype=float))
    if is_mesh(geom) or isinstance(geom, coal.ConvexBase):
        V, T = mesh_arrays(geom)  # every vertex and triangle: a changed mesh is other geometry
        return [*V.ravel(), *T.ravel().astype(float)]
    return [0.0]


def fingerprint(arm, gm: pin.GeometryModel) -> str:
    """A hash of everything the sphere model and the pairs depend on: joints, limits, shapes, SRDF."""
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
    srdf = getattr(arm.params, "srdf", None)
    if srdf is not None:  # the pairs an SRDF disables are part of the answer
        h.update(repr(sorted(tuple(sorted(p)) for p in srdf.pairs())).encode())
    return h.hexdigest()[:16]


def _f(x: float) -> str:
    return repr(round(float(x), 9)) if x != 0 else "0.0"


@dataclass
class CollisionData:
    """The sphere model and the self-collision pairs of one arm.

    Attributes:
        spheres: For each geometry object's name: ``(centres (k, 3), radii (k,))`` in the frame
            of its parent joint (m).
        enabled: Self pairs that are checked, as geometry-object names.
        disabled: Self pairs that are not checked, each with its reason (``"adjacent"``,
            ``"always"``, ``"never"``, ``"srdf"``).
        samples: Random configurations the pairs were computed from; seed: their seed.
        fingerprint: :func:`fingerprint` of the geometry they belong to.
        overrides_enable, overrides_disable: Hand overrides (link or geometry names).
        fractions: Per sampled pair, the fraction of the samples in which it collides.
        margin: A pair closer than this (m) in a sample was not called "never".
        cover: The cover method (:data:`~.cover.COVER_METHOD`) and ``tolerance`` (m) its mesh
            balls were fitted with.
        srdf: The SRDF file whose pairs were disabled (``None``: none).
    """

    spheres: dict[str, tuple[np.ndarray, np.ndarray]]
    enabled: list[tuple[str, str]]
    disabled: list[tuple[str, str, str]]
    samples: int
    seed: int
    fingerprint: str
    overrides_enable: list[tuple[str, str]] = field(default_factory=list)
    overrides_disable: list[tuple[str, str]] = field(default_factory=list)
    fractions: dict[tuple[str, str], float] = field(default_factory=dict)
    margin: float = PAIR_MARGIN
    cover: str = COVER_METHOD
    tolerance: float = MESH_TOLERANCE
    srdf: str | None = None

    @property
    def n_spheres(self) -> int:
        """How many balls the sphere model has in all."""
        return int(sum(len(r) for _, r in self.spheres.values()))

    # -- TOML --------------------------------------------------------------------------
    def to_toml(self) -> str:
        """The data as TOML text (deterministic)."""

        def frac(a: str, b: str) -> str:
            x = self.fractions.get((a, b))
            return "" if x is None else f", {_f(x)}"

        lines = [
            "# Collision data of an arm, generated by arm5_pin.collision.geometry (do not edit",
            "# the generated parts; edit [overrides] by hand: regeneration keeps them).",
            "#",
            "# [spheres]: every <collision> shape of the URDF covered by balls (centres in the",
            "# frame of the shape's joint, m): cylinders by balls on the axis, spacing <= radius,",
            "# radius sqrt(r^2 + (s/2)^2); boxes by a grid of cells of at most",
            f"# {BOX_CELL} m, each inside the ball through its corners; meshes by a set cover of",
            "# their triangles' patches with balls grown by [cover] tolerance_m from empty balls of",
            f"# the solid, each patch's three vertices in one ball; all grown by {SPHERE_PAD} m.",
            "#",
            "# [pairs]: like MoveIt's setup assistant: random configurations within the joint limits",
            "# were checked with coal; pairs of shapes on adjacent links, or in collision in at least",
            f"# {ALWAYS_FRACTION:.0%} of the samples (always), or in none and never closer than margin_m",
            "# (never), or disabled by the SRDF (srdf), are disabled; the rest are checked. The",
            "# number after a pair: the fraction of the samples in which it collides.",
            "",
            f'fingerprint = "{self.fingerprint}"',
            "",
            "[cover]",
            f'method = "{self.cover}"',
            f"tolerance_m = {_f(self.tolerance)}",
            "",
            "[pairs]",
            f"samples = {self.samples}",
            f"seed = {self.seed}",
            f"margin_m = {_f(self.margin)}",
            *([f"srdf = {_toml_string(self.srdf)}"] if self.srdf else []),
            "enabled = [",
            *[f'  ["{a}", "{b}"{frac(a, b)}],' for a, b in self.enabled],
            "]",
            "disabled = [",
            *[f'  ["{a}", "{b}", "{why}"{frac(a, b)}],' for a, b, why in self.disabled],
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
            lines.append("centres_m = [" + ", ".join("[" + ", ".join(_f(x) for x in row) + "]" for row in c) + "]")
            lines.append("radii_m = [" + ", ".join(_f(x) for x in r) + "]")
            lines.append("")
        return "\n".join(lines)

    @classmethod
    def from_toml(cls, text: str, source: str = "<text>") -> CollisionData:
        """Parse :meth:`to_toml` text (files without ``[cover]``, fractions or a margin too).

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
            cover = d.get("cover", {})
            fractions = {}
            for entry in pairs["enabled"]:
                if len(entry) > 2:
                    fractions[(entry[0], entry[1])] = float(entry[2])
            for entry in pairs["disabled"]:
                if len(entry) > 3:
                    fractions[(entry[0], entry[1])] = float(entry[3])
            return cls(
                spheres=spheres,
                enabled=[(str(p[0]), str(p[1])) for p in pairs["enabled"]],
                disabled=[(str(p[0]), str(p[1]), str(p[2])) for p in pairs["disabled"]],
                samples=int(pairs["samples"]),
                seed=int(pairs["seed"]),
                fingerprint=str(d["fingerprint"]),
                overrides_enable=[tuple(p) for p in ov.get("enable", [])],
                overrides_disable=[tuple(p) for p in ov.get("disable", [])],
                fractions=fractions,
                margin=float(pairs.get("margin_m", 0.0)),
                cover=str(cover.get("method", "")),
                tolerance=float(cover.get("tolerance_m", 0.0)),
                srdf=pairs.get("srdf"),
            )
        except (tomllib.TOMLDecodeError, KeyError, TypeError, ValueError, IndexError) as exc:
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


def _toml_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def compute_pairs(
    arm, gm: pin.GeometryModel, samples: int = PAIR_SAMPLES, seed: int = 0
) -> tuple[list[tuple[str, str]], list[tuple[str, str, str]]]:
    """Enabled and disabled self pairs from ``samples`` random configurations (:func:`~.pairs.pair_matrix`)."""
    m = pair_matrix(arm, gm, samples, seed)
    return m.enabled, m.disabled


@renamed(tolerance="tol")
def generate(
    arm,
    samples: int = PAIR_SAMPLES,
    seed: int = 0,
    keep: CollisionData | None = None,
    tol: float = MESH_TOLERANCE,
    margin: float = PAIR_MARGIN,
) -> CollisionData:
    """Compute the sphere model and the pairs of ``arm`` (hand overrides taken from ``keep``;
    ``tol``: the cover's mesh tolerance in m, ``tolerance`` its deprecated name)."""
    gm = arm_geometry(arm)
    meshes = sum(is_mesh(go.geometry) for go in gm.geometryObjects)
    if meshes:
        log.info("covering the %d meshes of %r with spheres (tolerance %.3f m)", meshes, arm, tol)
    spheres = make_spheres(gm, tol)
    m = pair_matrix(arm, gm, samples, seed, margin)
    srdf = getattr(arm.params, "srdf", None)
    return CollisionData(
        spheres=spheres,
        enabled=m.enabled,
        disabled=m.disabled,
        samples=samples,
        seed=seed,
        fingerprint=fingerprint(arm, gm),
        overrides_enable=list(keep.overrides_enable) if keep else [],
        overrides_disable=list(keep.overrides_disable) if keep else [],
        fractions=m.fractions,
        margin=margin,
        cover=COVER_METHOD,
        tolerance=tol,
        srdf=None if srdf is None else srdf.path,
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


def cache_dir() -> Path:
    """The user's cache of computed collision data: ``$XDG_CACHE_HOME/arm5-pin`` (``~/.cache/arm5-pin``)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "arm5-pin"


def _cache_file(fp: str) -> Path:
    key = hashlib.sha256(f"{COVER_METHOD} {MESH_TOLERANCE} {PAIR_SAMPLES} {PAIR_MARGIN}".encode()).hexdigest()[:8]
    return cache_dir() / f"collision-{fp}-{key}.toml"


def _fits(data: CollisionData, fp: str, has_meshes: bool) -> bool:
    """Whether stored ``data`` belongs to geometry ``fp`` and was covered with this method."""
    if data.fingerprint != fp:
        return False
    return not has_meshes or (data.cover == COVER_METHOD and data.tolerance == MESH_TOLERANCE)


def _read_cache(path: Path, fp: str, has_meshes: bool) -> CollisionData | None:
    try:
        data = CollisionData.from_toml(path.read_text("utf-8"), str(path))
    except (OSError, CollisionDataError) as exc:
        log.warning("ignoring the cached collision data %s (%s)", path, exc)
        return None
    return data if _fits(data, fp, has_meshes) else None


def _write_cache(path: Path, data: CollisionData) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".collision-", suffix=".toml")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(data.to_toml())
        os.replace(tmp, path)  # whole or not at all, even with several processes at once
        log.info("collision data cached in %s", path)
    except OSError as exc:
        log.warning("cannot cache the collision data in %s (%s): it will be computed again", path, exc)


@contextlib.contextmanager
def _cache_lock(path: Path) -> Iterator[None]:
    """One process at a time computes the data cached in ``path``: the others wait for it, then
    read its file (a lock file beside it; no lock where the cache folder cannot be written)."""
    lock = None
    if fcntl is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            lock = open(path.with_suffix(".lock"), "a")  # noqa: SIM115 (closed below)
        except OSError:
            lock = None
    if lock is None:
        yield
        return
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


_CACHE: dict[str, CollisionData] = {}


def collision_data(arm) -> CollisionData:
    """The collision data of ``arm``: stored beside its description, cached, or computed (see above)."""
    gm = arm_geometry(arm)
    fp = fingerprint(arm, gm)
    if fp in _CACHE:
        return _CACHE[fp]
    has_meshes = any(is_mesh(go.geometry) for go in gm.geometryObjects)
    path = data_path(arm)
    keep = None
    data = None
    if path is not None and path.is_file():
        keep = CollisionData.from_toml(path.read_text("utf-8"), str(path))
        if _fits(keep, fp, has_meshes):
            data = keep
        else:
            log.warning(
                "%s belongs to other geometry or cover (fingerprint %s, not %s): recomputing",
                path,
                keep.fingerprint,
                fp,
            )
    if data is None:
        cached = _cache_file(fp)
        with _cache_lock(cached):  # a process computing the same data: wait for it, then read its file
            data = _read_cache(cached, fp, has_meshes) if cached.is_file() else None
            if data is None:
                log.info("no stored collision data for %r: computing spheres and pairs", arm)
                data = generate(arm, keep=keep)
                _write_cache(cached, data)
                _CACHE[fp] = data
                return data
        # read from the cache: the same pairs (the SRDF's are in the fingerprint), named from this arm's files
        srdf = getattr(arm.params, "srdf", None)
        data.srdf = None if srdf is None else srdf.path
        if keep is not None:  # the description's hand overrides still count
            data.overrides_enable, data.overrides_disable = list(keep.overrides_enable), list(keep.overrides_disable)
    _CACHE[fp] = data
    return data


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
