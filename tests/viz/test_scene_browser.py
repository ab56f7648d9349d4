"""The scene in the viewer, in a real browser (Debian's chromium, headless, Playwright)."""

from __future__ import annotations

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.collision import Scene
from arm5_pin.viz import ArmViewer, ViewerInputError

pytestmark = pytest.mark.browser

UP = np.radians([90, 90, 0, 0, 90])
DOWN = np.radians([90, 0, -30, 0, 90])  # link5 on the table
OBJECTS = ["table", "conveyor", "conveyor_return", "station", "post", "ball", "block"]
CUBE_OBJ = """v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8
"""


def _scene(tmp_path) -> Scene:
    scene = Scene.paper()
    scene.add_cylinder("post", 0.02, 0.2, (-0.2, -0.2, 0.1))
    scene.add_sphere("ball", 0.03, (0.2, -0.2, 0.05))
    (tmp_path / "cube.obj").write_text(CUBE_OBJ)
    scene.add_mesh("block", tmp_path / "cube.obj", (0.0, -0.3, 0.0), scale=0.05)
    return scene


SCENE_JS = """(names) => names.map(n => {
    const o = viewer.scene.getObjectByName(n);
    let meshes = 0;
    if (o) o.traverseVisible(m => { if (m.isMesh) meshes++; });
    return meshes;
})"""

COLOUR_JS = """(name) => {
    const o = viewer.scene.getObjectByName(name);
    let c = null;
    if (o) o.traverse(m => { if (m.isMesh && c === null) c = m.material.color.toArray(); });
    return c;
}"""


@pytest.fixture(scope="module")
def page(chromium):
    return chromium(800, 600).new_page()


def test_scene_objects_red_links_and_the_plan_trace_in_the_page(page, tmp_path) -> None:
    arm = Arm.default()
    with ArmViewer(arm, q=DOWN, scene=_scene(tmp_path)) as viewer:
        assert {(c.a, c.b) for c in viewer.contacts} == {("link5", "table")}
        assert viewer.red_links and all(n.split("/")[-1].startswith("link5") for n in viewer.red_links)
        page.goto(viewer.url)
        page.wait_for_function(f"() => ({SCENE_JS})({OBJECTS!r}).every(n => n === 1)", timeout=30_000)
        node = viewer.red_links[0].split("/")[-1]
        page.wait_for_function(
            f"() => {{ const c = ({COLOUR_JS})('{node}'); return c && c[0] > 0.99 && c[1] < 0.01; }}", timeout=30_000
        )
        viewer.show(UP)  # free again: its own colour
        assert viewer.contacts == [] and viewer.red_links == []
        page.wait_for_function(
            f"() => {{ const c = ({COLOUR_JS})('{node}'); return c && !(c[0] > 0.99 && c[1] < 0.01); }}",
            timeout=30_000,
        )
        points = viewer.show_plan(np.stack([UP, np.radians([30, 90, 0, 0, 90])]))
        assert np.allclose(points[0], arm.fk(UP)[:3, 3])
        page.wait_for_function(
            "() => { const o = viewer.scene.getObjectByName('tool_path'); let n = 0;"
            " if (o) o.traverse(m => { if (m.isLine) n++; }); return n === 1; }",
            timeout=30_000,
        )
        viewer.animate((np.array([0.0, 1.0]), np.stack([UP, np.radians([30, 90, 0, 0, 90])])), rate_hz=10)
        html = viewer.save_html(tmp_path / "scene.html")
    page.goto(html.as_uri())  # the static page keeps the scene
    page.wait_for_function(f"() => ({SCENE_JS})({OBJECTS!r}).every(n => n === 1)", timeout=30_000)


def test_scene_argument_is_checked() -> None:
    with pytest.raises(ViewerInputError, match="scene"):
        ArmViewer(Arm.default(), scene="paper")
