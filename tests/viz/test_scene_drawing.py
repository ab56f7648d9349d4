"""One scene-to-meshcat drawing for the viewer and the control panel: the same objects, poses and colour."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import umsgpack

from arm5_pin import Arm
from arm5_pin.collision import Scene
from arm5_pin.panel import scene as panel_scene
from arm5_pin.viz import scene as viz_scene
from arm5_pin.viz import viewer as viz_viewer

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat

CUBE_OBJ = """v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8
"""


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> Scene:
    s = Scene.paper()  # a plane (the table top's floor) and boxes
    s.add_plane("floor", z=-0.01)
    s.add_cylinder("post", 0.02, 0.2, (-0.2, -0.2, 0.1))
    s.add_sphere("ball", 0.03, (0.2, -0.2, 0.05))
    path: Path = tmp_path_factory.mktemp("mesh") / "cube.obj"
    path.write_text(CUBE_OBJ)
    s.add_mesh("block", path, (0.0, -0.3, 0.0), scale=0.05)
    return s


def _scene_commands(recorder: panel_scene.SceneRecorder) -> dict[str, list[dict]]:
    """The recorded commands below ``/meshcat/scene/``, by object name."""
    out: dict[str, list[dict]] = {}
    for packed in recorder.snapshot():
        data = umsgpack.unpackb(packed)
        if data["path"].startswith("/meshcat/scene/"):
            out.setdefault(data["path"].split("/")[-1], []).append(data)
    return out


def test_the_viewer_and_the_panel_draw_with_the_same_function() -> None:
    assert viz_viewer.draw_scene is viz_scene.draw_scene is panel_scene.draw_scene
    assert viz_viewer.SCENE_COLOUR == panel_scene.SCENE_COLOUR == viz_scene.SCENE_COLOUR


def test_the_panel_scene_is_the_drawing_of_the_scene(arm: Arm, scene: Scene) -> None:
    drawn = _scene_commands(panel_scene.PanelScene(arm, scene).recorder)
    recorder = panel_scene.SceneRecorder()
    viz_scene.draw_scene(meshcat.Visualizer(window=recorder)["scene"], scene, slab=2.4 * arm.reach)
    alone = _scene_commands(recorder)
    names = [obj.name for obj in scene]
    assert sorted(drawn) == sorted(alone) == sorted(names)
    for name in names:  # the same geometry (uuids aside), material and pose
        a, b = drawn[name], alone[name]
        assert [c["type"] for c in a] == [c["type"] for c in b] == ["set_object", "set_transform"]
        obj_a, obj_b = a[0]["object"], b[0]["object"]
        assert obj_a["geometries"][0]["type"] == obj_b["geometries"][0]["type"]
        assert obj_a["materials"][0]["color"] == obj_b["materials"][0]["color"] == viz_scene.SCENE_COLOUR
        assert obj_a["materials"][0]["opacity"] == viz_scene.SCENE_OPACITY
        np.testing.assert_array_equal(a[1]["matrix"], b[1]["matrix"])


def test_each_kind_of_object_has_its_geometry_and_pose(scene: Scene) -> None:
    kinds = {obj.name: obj for obj in scene}
    geometry, T = viz_scene.scene_geometry(kinds["floor"], slab=1.1)
    assert type(geometry).__name__ == "Box" and tuple(geometry.lengths) == (1.1, 1.1, viz_scene.SLAB_THICKNESS)
    assert T[2, 3] == pytest.approx(-0.01 - viz_scene.SLAB_THICKNESS / 2) and np.allclose(T[:3, 2], [0, 0, 1])
    geometry, T = viz_scene.scene_geometry(kinds["post"], slab=1.0)
    assert type(geometry).__name__ == "Cylinder" and (geometry.radiusTop, geometry.height) == (0.02, 0.2)
    assert np.allclose(T[:3, 1], [0, 0, 1])  # meshcat's cylinder axis (y) onto the scene's z
    geometry, T = viz_scene.scene_geometry(kinds["ball"], slab=1.0)
    assert type(geometry).__name__ == "Sphere" and geometry.radius == 0.03
    geometry, T = viz_scene.scene_geometry(kinds["block"], slab=1.0)
    assert type(geometry).__name__ == "TriangularMeshGeometry"  # its convex hull, as the checks use
    assert np.allclose(T, kinds["block"].pose)
