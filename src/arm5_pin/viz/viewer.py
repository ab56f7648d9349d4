"""`ArmViewer`: the arm in meshcat, in the browser, on 127.0.0.1 only.

The viewer draws the arm from its URDF visuals with Pinocchio's ``MeshcatVisualizer``: the
generated URDF's primitives (one colour per link), or a URDF's own meshes (STL, DAE, OBJ,
with the URDF's material colours; DAE files keep their own materials), and adds what a
motion preview needs: the DH frames (for a URDF arm, the link frames) as axis triads,
a target marker (position and approach axis), the tool's path as a polyline, a translucent
"planned" arm next to the commanded one, animations of trajectories that play in the
browser, and a self-contained HTML export that opens from disk with no server.

Scene paths (meshcat, under ``/meshcat``):

==========================  ==============================================================
``arm5/visuals/<geometry>``  the commanded arm, one mesh per URDF visual (``link1_0`` ...)
``arm5/tool0``               a small sphere at the tool frame (``arm.tool_frame``)
``arm5_planned/visuals/...`` the planned arm (ghost), hidden until :meth:`show_planned`
``arm5_frames/<frame>``      ``dh0..dh<n>`` (or the link frames) as triads (x red, y green, z blue)
``target/point``             the target position; ``target/approach`` its approach axis
``tool_path``                the tool's path (polyline)
``scene/<object>``           the objects of a :class:`~arm5_pin.collision.Scene` (``scene=``)
==========================  ==============================================================

Meshes: STL and OBJ files are sent once per arm as indexed triangle meshes (float32 vertices,
each shared by its faces, flat shaded as the STL loader shades them): about a third of the STL
file, so the static page of the SO-101 arm shrinks from 54 MB to a fraction. The translucent
planned arm is built only when it is first shown (:meth:`show_planned`, ``animate(planned=)``);
an animation sends transforms only. ``decimate=`` keeps that fraction of each STL/OBJ mesh's
triangles (quadric decimation, ``fast-simplification``) for lighter pages still. DAE files keep
their own materials and are sent as they are.

With ``scene=`` the viewer draws the scene's objects (planes as a thin slab of 2.4 reach, boxes,
cylinders, spheres, meshes as their convex hulls; :func:`arm5_pin.viz.scene.draw_scene`, the same
drawing as the control panel's) in :data:`~arm5_pin.viz.scene.SCENE_COLOUR`, and :meth:`show` colours
the links that collide at the shown pose in :data:`COLLISION_COLOUR` (exact check with coal;
:attr:`contacts` holds the pairs). :meth:`show_plan` draws a planned motion's tool trace.

Units: positions in m, angles in rad, times in s, frame rates in Hz. The camera is framed to
the arm's size (:attr:`~arm5_pin.kinematics.model.Arm.reach`): the page draws ``/meshcat``
(and the floor grid) lowered by 0.33 reach (0.15 m for the paper's arm) so that meshcat's
camera, which orbits about the page's origin, turns about the middle of the workspace, and
the camera starts about 2.2 reach away; poses inside ``/meshcat`` are in base-frame
coordinates.

Example (starts a server on 127.0.0.1, stops it on exit):
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> with ArmViewer(Arm.default()) as viewer:            # doctest: +SKIP
    ...     viewer.show(np.radians([0, 60, -30, -30, 0]))
    ...     print(viewer.url)
    http://127.0.0.1:7000/static/
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import zmq

from .. import _validate
from .._deprecation import renamed, renamed_function
from ..kinematics.model import Arm
from ..trajectory import Resampleable
from .browser import screenshot_html
from .errors import ExportError, ServerError, ViewerInputError
from .process import MeshcatServer, check_loopback_url
from .scene import SCENE_COLOUR as SCENE_COLOUR  # where they were defined before
from .scene import SCENE_OPACITY as SCENE_OPACITY
from .scene import draw_scene

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.animation
    import meshcat.geometry as mg
    from pinocchio.visualize import MeshcatVisualizer

log = logging.getLogger(__name__)

ROOT = "arm5"
PLANNED_ROOT = "arm5_planned"
FRAMES_ROOT = "arm5_frames"
TOOL_NODE = f"{ROOT}/tool0"
TARGET_NODE = "target"
PATH_NODE = "tool_path"
SCENE_NODE = "scene"

#: RGBA of the planned (ghost) arm.
PLANNED_COLOUR = (0.55, 0.75, 1.0, 0.35)
#: RGB of the tool marker, the target, the tool path (0xRRGGBB).
TOOL_COLOUR = 0x202020
TARGET_COLOUR = 0xE0109A
PATH_COLOUR = 0x00A0C0
#: RGBA of a link in collision.
COLLISION_COLOUR = (1.0, 0.0, 0.0, 1.0)
#: meshcat's camera orbits about the page's origin: the arm and the floor grid are lowered by
#: CAMERA_TARGET_HEIGHT so that it orbits about a point of the workspace instead of the base.
#: The camera starts at CAMERA_OFFSET from that point (m, base_link axes). Both are for an arm
#: of reach CAMERA_REACH (the paper's arm) and scale with :func:`view_scale` for others.
CAMERA_TARGET_HEIGHT = 0.15
CAMERA_OFFSET = (0.34, -0.42, 0.16)
CAMERA_REACH = 0.46
#: Highest animation frame rate (Hz) the viewer takes (``MAX_FPS`` is its old name).
MAX_RATE_HZ = 240.0
MAX_FPS = MAX_RATE_HZ
#: Mesh formats the viewer sends as indexed triangle meshes (and can decimate).
COMPACT_FORMATS = (".stl", ".obj")
ZMQ_TIMEOUT_MS = 15000


TrajectoryLike = Resampleable | tuple[Sequence[float] | np.ndarray, Sequence[Sequence[float]] | np.ndarray]


def check_rate_hz(rate_hz: object, field: str = "rate_hz") -> float:
    """A frame rate in Hz: a number (not a string or a bool), finite, > 0 and at most 240."""
    try:
        value = _validate.real(rate_hz, field, error=ViewerInputError, unit="Hz")
    except ViewerInputError:
        raise ViewerInputError(field, f"expected a number of frames per second, got {rate_hz!r}") from None
    if value <= 0.0 or value > MAX_RATE_HZ:
        raise ViewerInputError(field, f"expected 0 < rate_hz <= {MAX_RATE_HZ:g} Hz, got {rate_hz!r}")
    return value


check_fps = renamed_function(check_rate_hz, "check_fps")


@renamed(fps="rate_hz")
def trajectory_samples(
    arm: Arm, trajectory: TrajectoryLike, rate_hz: float, field: str = "trajectory"
) -> tuple[np.ndarray, np.ndarray]:
    """Times (s, from 0) and configurations (rad, ``(N, nq)``) of a trajectory at ``rate_hz`` Hz.

    ``trajectory`` is an object with ``resample(rate_hz) -> (times, q)`` (the trajectory
    module's classes) or a pair ``(times, q)`` of arrays, which is interpolated linearly
    onto ``0, 1/rate_hz, 2/rate_hz, ...`` with the last time included exactly. Times must be
    finite and strictly increasing, configurations finite with one column per joint; errors
    name ``field`` (``trajectory.times``, ``trajectory.q``). ``fps`` is the deprecated name of
    ``rate_hz``.
    """
    fps = check_rate_hz(rate_hz)
    if isinstance(trajectory, Resampleable):
        times, q = trajectory.resample(fps)
        resample = False
    elif isinstance(trajectory, (tuple, list)) and len(trajectory) == 2:
        times, q = trajectory
        resample = True
    else:
        raise ViewerInputError(
            field, f"expected an object with resample(rate_hz) or a pair (times, q), got {type(trajectory).__name__}"
        )
    t = _validate.array(times, f"{field}.times", error=ViewerInputError, what="times")
    if t.ndim != 1 or t.size == 0:
        raise ViewerInputError(f"{field}.times", f"expected a non-empty 1-D array, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ViewerInputError(f"{field}.times", "contains NaN or infinite values")
    if t.size > 1 and not np.all(np.diff(t) > 0.0):
        raise ViewerInputError(f"{field}.times", "must be strictly increasing")
    raw = np.asarray(q) if isinstance(q, np.ndarray | list | tuple) else np.asarray(q, dtype=object)
    if raw.dtype.kind not in "iuf" or (isinstance(q, list | tuple) and _validate.first_bool(q) is not None):
        raise ViewerInputError(f"{field}.q", f"expected joint values (numbers, not strings or booleans), got {q!r:.80}")
    Q = raw.astype(float)  # NaN and infinities: arm.check_q below names the entry
    if Q.ndim != 2 or Q.shape != (t.size, arm.nq):
        raise ViewerInputError(
            f"{field}.q", f"expected shape ({t.size}, {arm.nq}) to match the {t.size} times, got {Q.shape}"
        )
    arm.check_q(Q, field=f"{field}.q", batched=True)
    t = t - t[0]
    if resample and t.size > 1:
        grid = np.arange(0.0, t[-1], 1.0 / fps)
        if t[-1] - grid[-1] < 1e-9:
            grid = grid[:-1]
        grid = np.append(grid, t[-1])
        Q = np.stack([np.interp(grid, t, Q[:, j]) for j in range(arm.nq)], axis=1)
        t = grid
    return t, Q


def view_scale(arm: Arm) -> float:
    """Size of ``arm`` relative to the paper's arm (reach / :data:`CAMERA_REACH`): camera distance, markers."""
    return max(arm.reach, 1e-3) / CAMERA_REACH


def _visual_model(arm: Arm, colour: tuple[float, float, float, float] | None = None) -> pin.GeometryModel:
    """The URDF's visual geometry (primitives or mesh files); ``colour`` overrides every RGBA (and DAE materials).

    Raises:
        ViewerInputError: Mesh files of the URDF were not found (pass ``package_dirs``).
    """
    missing = arm.params.urdf.missing_meshes if arm.params.urdf is not None else ()
    if missing:
        raise ViewerInputError(
            "arm",
            f"{len(missing)} mesh file(s) of the URDF not found ({', '.join(missing[:3])}); "
            "pass package_dirs= to Arm.from_urdf or [urdf] package_dirs",
        )
    geom = arm.geometry_model("visual")
    for obj in geom.geometryObjects:
        if colour is not None:
            obj.meshColor = np.array(colour, dtype=float)
            obj.overrideMaterial = True
    return geom


def check_decimate(decimate: object) -> float | None:
    """``None`` (full meshes) or the fraction of triangles to keep, in (0, 1]."""
    if decimate is None:
        return None
    if isinstance(decimate, bool) or not isinstance(decimate, int | float) or not 0.0 < float(decimate) <= 1.0:
        raise ViewerInputError("decimate", f"expected a fraction of triangles to keep in (0, 1], got {decimate!r}")
    return float(decimate)


_MESHES: dict[tuple[str, int, int, float | None], tuple[np.ndarray, np.ndarray]] = {}


def compact_mesh(path: str, decimate: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(V, 3)`` (float32, the file's units) and faces ``(F, 3)`` (uint32) of a mesh file,
    each vertex once; with ``decimate``, about that fraction of the triangles (quadric decimation)."""
    st = os.stat(path)
    key = (path, st.st_mtime_ns, st.st_size, decimate)
    if key not in _MESHES:
        import trimesh  # installed with yourdfpy

        mesh = trimesh.load(path, force="mesh", process=True)
        V, F = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
        if decimate is not None and decimate < 1.0 and len(F) > 16:
            try:
                import fast_simplification
            except ImportError as exc:
                raise ViewerInputError(
                    "decimate", "needs fast-simplification (pip install 'arm5-pin[viewer]')"
                ) from exc
            V, F = fast_simplification.simplify(V.astype(np.float32), F.astype(np.int32), 1.0 - decimate)
        if len(_MESHES) > 256:
            _MESHES.clear()
        _MESHES[key] = (np.ascontiguousarray(V, dtype=np.float32), np.ascontiguousarray(F, dtype=np.uint32))
    return _MESHES[key]


def _material_colour(rgba: Sequence[float]) -> int:
    return int(rgba[0] * 255) * 256**2 + int(rgba[1] * 255) * 256 + int(rgba[2] * 255)


class _CompactVisualizer(MeshcatVisualizer):
    """Pinocchio's meshcat visualizer, sending STL/OBJ meshes as indexed triangle meshes (optionally decimated)."""

    def __init__(self, model, collision_model, visual_model, decimate: float | None = None) -> None:
        super().__init__(model, collision_model, visual_model)
        self.decimate = decimate

    def loadViewerGeometryObject(self, geometry_object, geometry_type, color=None):  # noqa: N802 (Pinocchio's name)
        path = geometry_object.meshPath
        if not path or Path(path).suffix.lower() not in COMPACT_FORMATS or not Path(path).is_file():
            return super().loadViewerGeometryObject(geometry_object, geometry_type, color)
        V, F = compact_mesh(path, self.decimate)
        rgba = geometry_object.meshColor if color is None else color
        options: dict[str, Any] = {"color": _material_colour(rgba), "flatShading": True}
        if float(rgba[3]) != 1.0:
            options.update(transparent=True, opacity=float(rgba[3]))
        node = self.viewer[self.getViewerNodeName(geometry_object, geometry_type)]
        node.set_object(mg.TriangularMeshGeometry(V, F), mg.MeshPhongMaterial(**options))


def _three_position(p: Sequence[float]) -> list[float]:
    """base_link (x, y, z, z up) -> the camera's three.js coordinates (x, z, -y, y up)."""
    return [float(p[0]), float(p[2]), -float(p[1])]


class ArmViewer:
    """A live meshcat view of the arm, bound to 127.0.0.1.

    Args:
        arm: The arm (default: the paper's arm).
        zmq_url: Attach to a running meshcat server (``tcp://127.0.0.1:PORT``) instead of
            starting one. Such a server is left running by :meth:`close`.
        port: Web port of a started server; ``None`` picks a free one from 7000. A taken
            port raises :class:`~arm5_pin.viz.PortInUseError`.
        q: Configuration shown first (rad); default: the arm's neutral configuration.
        frames: Draw the DH frames as triads from the start.
        timeout: Seconds to wait for the server.
        scene: A :class:`~arm5_pin.collision.Scene`: drawn, and links colliding with it (or with
            each other) at the shown pose are coloured red.
        decimate: Keep this fraction (0, 1] of each STL/OBJ mesh's triangles (``None``: all).

    Use as a context manager (or call :meth:`close`): the server it started stops then.
    """

    def __init__(
        self,
        arm: Arm | None = None,
        *,
        zmq_url: str | None = None,
        port: int | None = None,
        q: np.ndarray | Sequence[float] | None = None,
        frames: bool = False,
        timeout: float = 20.0,
        scene: object = None,
        decimate: float | None = None,
    ) -> None:
        self.arm = arm if arm is not None else Arm.default()
        self.decimate = check_decimate(decimate)
        self.scene = scene
        self.checker = None
        self.contacts: list = []
        self._red: set[str] = set()
        if scene is not None:
            from ..collision import CollisionChecker, Scene

            if not isinstance(scene, Scene):
                raise ViewerInputError("scene", f"expected a Scene, got {type(scene).__name__}")
            self.checker = CollisionChecker(self.arm, scene)
        q0 = self.arm.neutral() if q is None else self.arm.check_q(q, field="q")
        self.server: MeshcatServer | None = None
        if zmq_url is None:
            self.server = MeshcatServer(port=port, timeout=timeout)
            zmq_url = self.server.zmq_url
        else:
            if port is not None:
                raise ViewerInputError("port", "give either zmq_url (attach) or port (start), not both")
            check_loopback_url(zmq_url)
            _probe(zmq_url, timeout)
        self.zmq_url: str = zmq_url
        self._closed = False
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL
                self._vis = meshcat.Visualizer(zmq_url=zmq_url)
            sock = self._vis.window.zmq_socket
            sock.setsockopt(zmq.RCVTIMEO, ZMQ_TIMEOUT_MS)
            sock.setsockopt(zmq.SNDTIMEO, ZMQ_TIMEOUT_MS)
            sock.setsockopt(zmq.LINGER, 0)
            self.url: str = self._vis.url()
            self._build_scene(frames)
            self.show(q0)
        except BaseException:
            self.close()
            raise

    # -- scene -------------------------------------------------------------------------------
    def _build_scene(self, frames: bool) -> None:
        arm = self.arm
        with self._talking():
            self._vis[ROOT].delete()
            for node in (PLANNED_ROOT, FRAMES_ROOT, TARGET_NODE, PATH_NODE):
                self._vis[node].delete()
            self._arm_viz = _CompactVisualizer(arm.model, None, _visual_model(arm), self.decimate)
            self._arm_viz.initViewer(viewer=self._vis)
            self._arm_viz.loadViewerModel(rootNodeName=ROOT)
            self._planned: _CompactVisualizer | None = None  # built when first shown
            scale = view_scale(arm)
            self._vis[TOOL_NODE].set_object(mg.Sphere(0.008 * scale), mg.MeshPhongMaterial(color=TOOL_COLOUR))
            self.frame_names = arm.dh_frames or arm.link_frames
            for name in self.frame_names:
                self._vis[f"{FRAMES_ROOT}/{name}"].set_object(mg.triad(0.05 * scale))
            self._vis[FRAMES_ROOT].set_property("visible", bool(frames))
            lowered = _translation(np.array([0.0, 0.0, -CAMERA_TARGET_HEIGHT * scale]))
            self._vis.set_transform(lowered)  # /meshcat: everything drawn here
            self._vis["/Grid"].set_transform(lowered)
            camera = [c * scale for c in CAMERA_OFFSET]
            self._vis["/Cameras/default/rotated/<object>"].set_property("position", _three_position(camera))
            self._vis["/Axes"].set_property("visible", False)  # dh0 is the base frame
            if self.scene is not None:
                self._draw_scene(self.scene)
        self._frames_visible = bool(frames)
        self.q: np.ndarray = arm.neutral()
        self.q_planned: np.ndarray | None = None
        self.target: tuple[np.ndarray, np.ndarray | None] | None = None

    def _draw_scene(self, scene) -> None:
        """Draw every object of ``scene`` under ``scene/<name>`` (planes as a slab of 2.4 reach)."""
        draw_scene(self._vis[SCENE_NODE], scene, slab=2.4 * max(self.arm.reach, 0.1))

    @property
    def _planned_viz(self) -> _CompactVisualizer:
        """The translucent planned arm, sent to the browser the first time it is needed."""
        if self._planned is None:
            with self._talking():
                viz = _CompactVisualizer(self.arm.model, None, _visual_model(self.arm, PLANNED_COLOUR), self.decimate)
                viz.initViewer(viewer=self._vis)
                viz.loadViewerModel(rootNodeName=PLANNED_ROOT)
                self._vis[PLANNED_ROOT].set_property("visible", False)
            self._planned = viz
        return self._planned

    def _colour_collisions(self, q: np.ndarray) -> None:
        """Colour the links in collision at ``q`` red, the others back to their own colours."""
        if self.checker is None:
            return
        report = self.checker.check(q)
        self.contacts = report.contacts
        red = {name for c in report.contacts for name in (c.a, c.b)}
        viz = self._arm_viz
        for obj in viz.visual_model.geometryObjects:
            link = self.arm.model.frames[obj.parentFrame].name
            node = viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)
            if link in red and node not in self._red:
                self._vis[node].set_property("color", list(COLLISION_COLOUR))
                self._red.add(node)
            elif link not in red and node in self._red:
                self._vis[node].set_property("color", [float(c) for c in obj.meshColor])
                self._red.discard(node)

    @property
    def red_links(self) -> list[str]:
        """Visual nodes currently coloured as in collision."""
        return sorted(self._red)

    @contextlib.contextmanager
    def _talking(self) -> Iterator[None]:
        """Turn a server that stopped answering into a :class:`ServerError`."""
        if self._closed:
            raise ServerError("the viewer is closed")
        try:
            yield
        except zmq.Again:
            self._closed = True
            raise ServerError(
                f"the meshcat server at {self.zmq_url} did not answer within {ZMQ_TIMEOUT_MS / 1000:g} s"
            ) from None

    def _placements(self, viz: MeshcatVisualizer, q: np.ndarray) -> dict[str, np.ndarray]:
        """Scene path -> 4x4 pose (base_link) of every visual of ``viz`` at ``q``."""
        pin.forwardKinematics(viz.model, viz.data, q)
        pin.updateGeometryPlacements(viz.model, viz.data, viz.visual_model, viz.visual_data)
        out = {}
        for k, obj in enumerate(viz.visual_model.geometryObjects):
            T = viz.visual_data.oMg[k].homogeneous @ np.diag(np.append(np.asarray(obj.meshScale), 1.0))
            out[viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)] = T
        return out

    def _arm_poses(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Scene path -> pose of every moving object of the commanded arm at ``q``."""
        poses = self._placements(self._arm_viz, q)
        poses[TOOL_NODE] = self.arm.fk(q)
        if self._frames_visible:
            for name, T in self.arm.frame_poses(q, self.frame_names).items():
                poses[f"{FRAMES_ROOT}/{name}"] = T
        return poses

    # -- poses -------------------------------------------------------------------------------
    def show(self, q: np.ndarray | Sequence[float]) -> np.ndarray:
        """Show the commanded arm at ``q`` (rad, one value per joint). Returns q checked.

        ``q`` of the wrong length or with NaN raises
        :class:`~arm5_pin.ConfigurationError` before anything is sent.
        """
        q = self.arm.check_q(q, field="q")
        poses = self._arm_poses(q)
        with self._talking():
            for path, T in poses.items():
                self._vis[path].set_transform(T)
            self._colour_collisions(q)
        self.q = q
        return q

    def show_planned(self, q: np.ndarray | Sequence[float] | None) -> None:
        """Show the planned pose ``q`` (rad) as a translucent second arm; ``None`` hides it."""
        if q is None:
            if self._planned is not None:
                with self._talking():
                    self._vis[PLANNED_ROOT].set_property("visible", False)
            self.q_planned = None
            return
        q = self.arm.check_q(q, field="q_planned")
        poses = self._placements(self._planned_viz, q)
        with self._talking():
            for path, T in poses.items():
                self._vis[path].set_transform(T)
            self._vis[PLANNED_ROOT].set_property("visible", True)
        self.q_planned = q

    def set_arm_visible(self, visible: bool) -> None:
        """Show or hide the commanded arm (its meshes and the tool marker)."""
        with self._talking():
            self._vis[ROOT].set_property("visible", bool(visible))

    def show_frames(self, visible: bool = True) -> None:
        """Draw (or hide) the DH frames ``dh0``..``dh<n>`` (URDF arm: link frames) as x/y/z = red/green/blue triads."""
        self._frames_visible = bool(visible)
        with self._talking():
            if visible:
                for name, T in self.arm.frame_poses(self.q, self.frame_names).items():
                    self._vis[f"{FRAMES_ROOT}/{name}"].set_transform(T)
            self._vis[FRAMES_ROOT].set_property("visible", bool(visible))

    @property
    def frames_visible(self) -> bool:
        """Whether the DH frames are drawn."""
        return self._frames_visible

    def set_target(
        self,
        position: Sequence[float] | np.ndarray,
        approach: Sequence[float] | np.ndarray | None = None,
        length: float = 0.06,
    ) -> None:
        """Mark a target: a sphere at ``position`` (m, base_link) and an arrow ``length`` m long
        that ends at the target along the unit ``approach`` axis (the direction the tool moves
        in; e.g. ``(0, 0, -1)`` for a top-down grasp). ``approach=None`` draws the point only.
        """
        p = _finite_vector(position, "position", 3)
        a = None
        if approach is not None:
            a = _finite_vector(approach, "approach", 3)
            norm = float(np.linalg.norm(a))
            if norm < 1e-9:
                raise ViewerInputError("approach", f"must be a nonzero vector, got {a.tolist()}")
            a = a / norm
        length = _validate.positive(length, "length", error=ViewerInputError, unit="m")
        with self._talking():
            self._vis[f"{TARGET_NODE}/point"].set_object(mg.Sphere(0.012), mg.MeshPhongMaterial(color=TARGET_COLOUR))
            self._vis[f"{TARGET_NODE}/point"].set_transform(_translation(p))
            node = self._vis[f"{TARGET_NODE}/approach"]
            if a is None:
                node.delete()
            else:
                node.set_object(
                    mg.Cylinder(length, 0.003), mg.MeshPhongMaterial(color=TARGET_COLOUR, opacity=0.8, transparent=True)
                )
                # meshcat cylinders run along their local y axis, centred at the origin.
                T = _frame_with_y_axis(a)
                T[:3, 3] = p - a * (length / 2.0 + 0.012)
                node.set_transform(T)
        self.target = (p, a)

    def clear_target(self) -> None:
        """Remove the target marker."""
        with self._talking():
            self._vis[TARGET_NODE].delete()
        self.target = None

    def show_path(self, points: np.ndarray | Sequence[Sequence[float]] | None) -> None:
        """Draw a polyline through ``points`` (m, ``(N, 3)``, base_link); ``None`` removes it."""
        if points is None:
            with self._talking():
                self._vis[PATH_NODE].delete()
            return
        P = _validate.array(points, "points", error=ViewerInputError, what="points")
        if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 2:
            raise ViewerInputError("points", f"expected an (N, 3) array with N >= 2, got shape {P.shape}")
        if not np.all(np.isfinite(P)):
            raise ViewerInputError("points", "contains NaN or infinite values")
        with self._talking():
            self._vis[PATH_NODE].set_object(
                mg.Line(mg.PointsGeometry(P.T.astype(np.float32)), mg.LineBasicMaterial(color=PATH_COLOUR, linewidth=2))
            )

    def show_tool_path(self, q_path: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
        """Draw the path of the tool frame through configurations ``(N, nq)`` (rad). Returns the points (m)."""
        Q = self.arm.check_q(q_path, field="q_path", batched=True)
        points = self.arm.fk(Q)[..., :3, 3].reshape(-1, 3)
        self.show_path(points)
        return points

    def show_plan(self, result: object) -> np.ndarray:
        """Draw the tool trace of a planned motion: a :func:`~arm5_pin.planning.plan_path` result (its
        timed trajectory, sampled at 100 Hz), a trajectory, or a ``(K, n)`` joint path. Returns the points (m)."""
        traj = getattr(result, "trajectory", result)
        if traj is None:
            raise ViewerInputError("result", "the plan has no trajectory (it did not succeed)")
        if isinstance(traj, Resampleable):
            _, Q = traj.resample(100.0)
        else:
            Q = np.asarray(traj, dtype=float)
        return self.show_tool_path(Q)

    # -- animation ---------------------------------------------------------------------------
    @renamed(fps="rate_hz")
    def animate(
        self,
        trajectory: TrajectoryLike,
        rate_hz: float = 30.0,
        *,
        planned: TrajectoryLike | None = None,
        play: bool = True,
        repetitions: int = 1,
        path: bool = True,
    ) -> float:
        """Play ``trajectory`` in the viewer (and in :meth:`save_html`'s page). Returns its duration (s).

        ``trajectory`` is an object with ``resample(rate_hz)`` (the trajectory module) or a
        pair ``(times [s] (N,), q [rad] (N, nq))``; it is sampled at ``rate_hz`` Hz (``fps`` is
        its deprecated name) and the browser interpolates between samples. The animation runs from t = 0 to the last
        sample and stays at its last pose; ``path`` also draws the tool's path. ``planned``,
        a second trajectory of the same kind, moves the translucent planned arm alongside
        (e.g. the plan against what was commanded after limits). Everything is checked
        before anything is sent.
        """
        if not isinstance(repetitions, int) or repetitions < 1:
            raise ViewerInputError("repetitions", f"expected an integer >= 1, got {repetitions!r}")
        t, Q = trajectory_samples(self.arm, trajectory, rate_hz)
        tp, Qp = (None, None)
        if planned is not None:
            tp, Qp = trajectory_samples(self.arm, planned, rate_hz, field="planned")
        fps = check_rate_hz(rate_hz)
        anim = meshcat.animation.Animation(default_framerate=fps)
        for tk, qk in zip(t, Q, strict=True):
            with anim.at_frame(self._vis, float(tk) * fps) as frame:
                for node, T in self._arm_poses(qk).items():
                    frame[node].set_transform(T)
        if tp is not None and Qp is not None:
            for tk, qk in zip(tp, Qp, strict=True):
                with anim.at_frame(self._vis, float(tk) * fps) as frame:
                    for node, T in self._placements(self._planned_viz, qk).items():
                        frame[node].set_transform(T)
            self.show_planned(Qp[-1])
        if path:
            self.show_tool_path(Q)
        self.show(Q[-1])
        with self._talking():
            self._vis.set_animation(anim, play=play, repetitions=repetitions)
        duration = float(max(t[-1], tp[-1] if tp is not None else 0.0))
        log.info("animation of %d samples, %.3f s at %g Hz", len(t), duration, fps)
        return duration

    # -- output ------------------------------------------------------------------------------
    def static_html(self) -> str:
        """A self-contained HTML page of the current scene (and its animation); no server needed."""
        with self._talking():
            return self._vis.static_html()

    def save_html(self, path: str | Path) -> Path:
        """Write :meth:`static_html` to ``path``, creating missing parent folders (as ``to_csv`` does);
        raises :class:`~arm5_pin.viz.ExportError` if it cannot."""
        path = Path(path)
        html = self.static_html()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(html, encoding="utf-8")
        except OSError as exc:
            raise ExportError(f"save_html: cannot write {str(path)!r}: {exc.strerror or exc}") from exc
        return path

    def save_png(self, path: str | Path, width: int = 800, height: int = 600) -> Path:
        """A screenshot of the current scene (PNG, ``width`` x ``height`` px) by headless chromium."""
        return screenshot_html(self.static_html(), path, width=width, height=height)

    def jupyter_cell(self, height: int = 400) -> Any:
        """The live viewer inline in a notebook cell (an IPython ``HTML`` iframe to :attr:`url`)."""
        from IPython.display import HTML

        return HTML(self._iframe(height))

    def static_cell(self, height: int = 400) -> Any:
        """A snapshot of the scene inline in a notebook, independent of the server."""
        from html import escape

        from IPython.display import HTML

        return HTML(
            f'<div style="height: {int(height)}px; width: 100%; resize: both; overflow: hidden">'
            f'<iframe srcdoc="{escape(self.static_html(), quote=True)}" '
            'style="width: 100%; height: 100%; border: none"></iframe></div>'
        )

    def _iframe(self, height: int = 400) -> str:
        return (
            f'<div style="height: {int(height)}px; width: 100%; resize: both; overflow: hidden">'
            f'<iframe src="{self.url}" style="width: 100%; height: 100%; border: none"></iframe></div>'
        )

    def _repr_html_(self) -> str:
        return self._iframe()

    # -- life cycle --------------------------------------------------------------------------
    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run."""
        return self._closed and (self.server is None or not self.server.running)

    def close(self) -> None:
        """Disconnect, and stop the server if this viewer started it. Safe to call twice."""
        self._closed = True
        vis = getattr(self, "_vis", None)
        if vis is not None:
            with contextlib.suppress(Exception):
                vis.window.zmq_socket.close(linger=0)
        if self.server is not None:
            self.server.close()

    def __enter__(self) -> ArmViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"ArmViewer(url={getattr(self, 'url', None)!r}, closed={self._closed})"


def _probe(zmq_url: str, timeout: float) -> None:
    """Ask the server at ``zmq_url`` for its URL, or raise :class:`ServerError` after ``timeout`` s."""
    ctx = zmq.Context.instance()
    sock = ctx.socket(zmq.REQ)
    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.RCVTIMEO, int(timeout * 1000))
    try:
        sock.connect(zmq_url)
        sock.send(b"url")
        sock.recv()
    except zmq.Again:
        raise ServerError(f"no meshcat server answers at {zmq_url} (waited {timeout:g} s)") from None
    finally:
        sock.close(linger=0)


def _finite_vector(v: Sequence[float] | np.ndarray, field: str, n: int) -> np.ndarray:
    a = _validate.array(v, field, error=ViewerInputError)  # strings and booleans are no coordinates
    if a.shape != (n,):
        raise ViewerInputError(field, f"expected {n} values, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ViewerInputError(field, f"contains NaN or infinite values: {a.tolist()}")
    return a


def _translation(p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _frame_with_y_axis(y: np.ndarray) -> np.ndarray:
    """A 4x4 rotation whose y axis is the unit vector ``y``."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, y, z
    return T
