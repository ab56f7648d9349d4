"""The panel's 3-D scene: meshcat commands made in this process, sent over the panel's websocket.

No meshcat server runs: :class:`SceneRecorder` stands in for meshcat's ZeroMQ window, so that
``meshcat.Visualizer`` (and Pinocchio's ``MeshcatVisualizer``) produce their usual commands,
which are packed with msgpack exactly as meshcat's own server forwards them; the page hands
them to meshcat's bundled viewer (``MeshCat.Viewer.handle_command_bytearray``). The recorder
keeps the latest command per scene path, so that a page that connects later gets the whole
scene at once.

:class:`PanelScene` draws, under ``/meshcat``:

================================  ========================================================
``board/visuals/...``             the arm as the board reports it (its pulses, through the
                                  servo calibration); hidden while the outputs are off
``command/visuals/...``           the commanded arm, a translucent ghost
``preview/visuals/...``           the previewed IK goal, translucent orange, hidden without
``preview_path``                  the previewed move's tool path
``trace``                         the board's tool trace (the last positions)
``target``                        the IK target position
``collision/visuals/...``         the links in collision of the last refused configuration,
                                  red, at that configuration; hidden without
``scene/<name>``                  the scene's objects (:class:`arm5_pin.collision.Scene`), drawn
                                  as the viewer draws them (:func:`arm5_pin.viz.scene.draw_scene`)
================================  ========================================================
"""

from __future__ import annotations

import time
import warnings
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin
import umsgpack

from ..kinematics.model import Arm
from ..viz.scene import SCENE_COLOUR as SCENE_COLOUR  # the viewer's and the panel's one drawing
from ..viz.scene import draw_scene

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from pinocchio.visualize import MeshcatVisualizer

BOARD, COMMAND, PREVIEW, COLLISION = "board", "command", "preview", "collision"
GHOST_RGBA = (0.55, 0.75, 1.0, 0.35)
PREVIEW_RGBA = (1.0, 0.6, 0.1, 0.35)
COLLISION_RGBA = (0.9, 0.05, 0.05, 0.8)
TRACE_COLOUR = 0x00A0C0
PREVIEW_PATH_COLOUR = 0xFF8000
TARGET_COLOUR = 0xE0109A
#: The scene is lowered so that meshcat's camera (which orbits the page's origin) turns about
#: the middle of the workspace; the camera starts at CAMERA_OFFSET from there (m, base axes).
CAMERA_TARGET_HEIGHT = 0.15
CAMERA_OFFSET = (0.34, -0.42, 0.16)


class SceneRecorder:
    """A meshcat "window" that records commands instead of sending them to a server.

    :meth:`send` keeps the packed command as the latest for its path (a ``delete`` drops every
    command below its path) and appends it to :attr:`outbox`, from which the server takes what
    it broadcasts.
    """

    def __init__(self) -> None:
        self.state: OrderedDict[tuple[str, str, str], bytes] = OrderedDict()
        self.outbox: list[bytes] = []
        self.web_url = ""

    def send(self, command: Any) -> None:
        data = command.lower()
        packed = umsgpack.packb(data)
        path = data.get("path", "")
        kind = data["type"]
        if kind == "delete":
            for key in [k for k in self.state if k[0] == path or k[0].startswith(path + "/")]:
                del self.state[key]
        key = (path, kind, str(data.get("property", "")))
        if kind == "set_object":
            self.state.pop((path, "delete", ""), None)
        self.state.pop(key, None)
        self.state[key] = packed
        self.outbox.append(packed)

    def take(self) -> list[bytes]:
        """The commands sent since the last call."""
        out, self.outbox = self.outbox, []
        return out

    def snapshot(self) -> list[bytes]:
        """Every command a new page needs to build the current scene."""
        return list(self.state.values())


def _visual_model(arm: Arm, rgba: Sequence[float] | None) -> pin.GeometryModel:
    geom = pin.buildGeomFromUrdfString(arm.model, arm.urdf, pin.GeometryType.VISUAL)
    if rgba is not None:
        for obj in geom.geometryObjects:
            obj.meshColor = np.array(rgba, dtype=float)
    return geom


def _translation(p: Sequence[float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


class PanelScene:
    """The arm (board, commanded ghost, preview), traces and scene objects, as meshcat commands."""

    def __init__(self, arm: Arm | None = None, scene: Any = None) -> None:
        self.arm = arm if arm is not None else Arm.default()
        self.recorder = SceneRecorder()
        self.vis = meshcat.Visualizer(window=self.recorder)
        self._viz: dict[str, MeshcatVisualizer] = {}
        for root, rgba in ((BOARD, None), (COMMAND, GHOST_RGBA), (PREVIEW, PREVIEW_RGBA), (COLLISION, COLLISION_RGBA)):
            viz = MeshcatVisualizer(self.arm.model, None, _visual_model(self.arm, rgba))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                viz.initViewer(viewer=self.vis)
            viz.loadViewerModel(rootNodeName=root)
            self._viz[root] = viz
        self.vis[PREVIEW].set_property("visible", False)
        self.vis[COLLISION].set_property("visible", False)
        viz = self._viz[COLLISION]
        #: viewer node of each visual geometry of the arm, by the link it belongs to
        self.link_nodes: dict[str, list[str]] = {}
        for obj in viz.visual_model.geometryObjects:
            link = self.arm.model.frames[obj.parentFrame].name
            self.link_nodes.setdefault(link, []).append(viz.getViewerNodeName(obj, pin.GeometryType.VISUAL))
        self.vis[BOARD].set_property("visible", False)
        lowered = _translation([0.0, 0.0, -CAMERA_TARGET_HEIGHT])
        self.vis.set_transform(lowered)
        self.vis["/Grid"].set_transform(lowered)
        self.vis["/Axes"].set_property("visible", False)
        p = CAMERA_OFFSET
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", [p[0], p[2], -p[1]])
        if scene is not None:
            draw_scene(self.vis["scene"], scene, slab=2.4 * max(self.arm.reach, 0.1))
        self._last: dict[str, np.ndarray | None] = {BOARD: None, COMMAND: None}
        self._trace_len = 0
        self._trace_time = 0.0
        self._preview_key: Any = None
        self._collision_key: Any = None

    def _pose(self, root: str, q: np.ndarray) -> None:
        viz = self._viz[root]
        pin.forwardKinematics(viz.model, viz.data, q)
        pin.updateGeometryPlacements(viz.model, viz.data, viz.visual_model, viz.visual_data)
        for k, obj in enumerate(viz.visual_model.geometryObjects):
            T = viz.visual_data.oMg[k].homogeneous @ np.diag(np.append(np.asarray(obj.meshScale), 1.0))
            self.vis[viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)].set_transform(T)

    def update(self, snapshot: dict[str, Any]) -> list[bytes]:
        """The commands that bring the scene to a controller snapshot (only what changed)."""
        q_cmd = np.asarray(snapshot["q_cmd"], dtype=float)
        last = self._last[COMMAND]
        if last is None or np.max(np.abs(last - q_cmd)) > 1e-5:
            self._pose(COMMAND, q_cmd)
            self._last[COMMAND] = q_cmd
        qb = snapshot.get("q_board")
        last = self._last[BOARD]
        if qb is None:
            if last is not None or self._trace_len == 0:
                self.vis[BOARD].set_property("visible", False)
                self._last[BOARD] = None
        else:
            qb = np.asarray(qb, dtype=float)
            if last is None:
                self.vis[BOARD].set_property("visible", True)
            if last is None or np.max(np.abs(last - qb)) > 1e-5:
                self._pose(BOARD, qb)
                self._last[BOARD] = qb
        trace = snapshot.get("trace") or []
        now = time.monotonic()
        if len(trace) >= 2 and len(trace) != self._trace_len and now - self._trace_time > 0.25:
            self._trace_time = now
            P = np.asarray(trace, dtype=np.float32).T
            self.vis["trace"].set_object(
                mg.Line(mg.PointsGeometry(P), mg.LineBasicMaterial(color=TRACE_COLOUR, linewidth=2))
            )
            self._trace_len = len(trace)
        prev = snapshot.get("preview_full")
        key = None if prev is None else (tuple(prev["q"]), tuple(prev["position"]))
        if key != self._preview_key:
            self._preview_key = key
            if prev is None:
                self.vis[PREVIEW].set_property("visible", False)
                self.vis["preview_path"].delete()
                self.vis["target"].delete()
            else:
                self._pose(PREVIEW, np.asarray(prev["q"], dtype=float))
                self.vis[PREVIEW].set_property("visible", True)
                path = np.asarray(prev["path"], dtype=np.float32)
                if len(path) >= 2:
                    self.vis["preview_path"].set_object(
                        mg.Line(mg.PointsGeometry(path.T), mg.LineBasicMaterial(color=PREVIEW_PATH_COLOUR))
                    )
                self.vis["target"].set_object(mg.Sphere(0.01), mg.MeshPhongMaterial(color=TARGET_COLOUR))
                self.vis["target"].set_transform(_translation(prev["position"]))
        col = snapshot.get("collision")
        key = None if col is None else (tuple(col["q"]), tuple(tuple(p) for p in col["links"]))
        if key != self._collision_key:
            self._collision_key = key
            if col is None:
                self.vis[COLLISION].set_property("visible", False)
            else:
                self._pose(COLLISION, np.asarray(col["q"], dtype=float))
                hit = {name for pair in col["links"] for name in pair}
                for link, nodes in self.link_nodes.items():
                    for node in nodes:
                        self.vis[node].set_property("visible", link in hit)
                self.vis[COLLISION].set_property("visible", True)
        return self.recorder.take()
