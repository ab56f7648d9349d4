"""The static page of an animation carries each mesh once, compactly: an SO-101 page was 54 MB.

STL and OBJ meshes go to the browser as indexed triangle meshes (each vertex once, float32),
the translucent planned arm only when it is shown, an animation only transforms; ``decimate``
keeps a fraction of the triangles. The browser test loads such a page from disk in chromium and
finds every visual.
"""

from __future__ import annotations

import base64
import re
import sysconfig
from pathlib import Path

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.trajectory import plan_move
from arm5_pin.viz import ArmViewer, ViewerInputError
from arm5_pin.viz.viewer import compact_mesh

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
SO100 = ROBOTS / "so_arm_description/urdf/so100.urdf"


@pytest.fixture(scope="module")
def so100() -> Arm:
    return Arm.from_urdf(SO100, tip="gripper", locked=["gripper"])


def _motion(arm: Arm):
    q0 = arm.clip_to_limits(arm.neutral() * 0.5)
    return plan_move(q0, arm.clip_to_limits(q0 + 0.5), duration=3.0, profile="quintic")


def _payload(html: str) -> bytes:
    """The scene commands in the page (base64 decoded msgpack), without meshcat's own script."""
    return b"".join(base64.b64decode(m) for m in re.findall(r"base64,([A-Za-z0-9+/=]+)", html))


def _payload_bytes(html: str) -> int:
    return len(_payload(html))


def _stl_bytes(arm: Arm) -> int:
    geom = arm.geometry_model("visual")
    return sum(Path(o.meshPath).stat().st_size for o in geom.geometryObjects if o.meshPath.lower().endswith(".stl"))


def test_an_animation_page_holds_each_mesh_once_and_smaller_than_its_stl(so100: Arm) -> None:
    with ArmViewer(so100) as viewer:
        viewer.animate(_motion(so100), rate_hz=30)
        html = viewer.static_html()
        assert b"/arm5/visuals/" in _payload(html)
        assert b"/arm5_planned/" not in _payload(html)  # the planned arm was never shown: not sent
        viewer.show_planned(so100.neutral())
        with_ghost = viewer.static_html()
    stl = _stl_bytes(so100)
    # before: every STL file twice (the arm and its hidden ghost), 2.0x the STL bytes and more
    assert _payload_bytes(html) < 0.45 * stl
    assert b"/arm5_planned/" in _payload(with_ghost) and _payload_bytes(with_ghost) < 0.85 * stl


def test_compact_meshes_are_the_files_triangles(so100: Arm) -> None:
    import trimesh

    path = str(ROBOTS / "so_arm_description/meshes/so100/Base.stl")
    V, F = compact_mesh(path)
    ref = trimesh.load(path, force="mesh")
    assert V.dtype == np.float32 and F.dtype == np.uint32
    assert len(F) == len(ref.faces) and len(V) < 0.6 * 3 * len(F)  # vertices shared by their faces
    np.testing.assert_allclose(np.sort(V[F].reshape(-1, 3), axis=0), np.sort(ref.triangles.reshape(-1, 3), axis=0))
    V4, F4 = compact_mesh(path, 0.25)
    assert 0.2 * len(F) < len(F4) < 0.3 * len(F)
    lo, hi = V.min(axis=0), V.max(axis=0)
    assert np.all(V4.min(axis=0) >= lo - 0.05 * (hi - lo)) and np.all(V4.max(axis=0) <= hi + 0.05 * (hi - lo))


def test_decimate_makes_the_page_lighter_and_is_checked(so100: Arm) -> None:
    with ArmViewer(so100, decimate=0.25) as viewer:
        viewer.animate(_motion(so100), rate_hz=30)
        light = _payload_bytes(viewer.static_html())
    assert light < 0.35 * 0.45 * _stl_bytes(so100)
    for bad in (0.0, 1.5, -1, "0.5", True, float("nan")):
        with pytest.raises(ViewerInputError, match=r"decimate: expected a fraction of triangles to keep in \(0, 1\]"):
            ArmViewer(so100, decimate=bad)


@pytest.mark.browser
def test_the_compact_page_loads_from_disk_with_every_visual(so100: Arm, tmp_path: Path, chromium) -> None:
    with ArmViewer(so100) as viewer:
        viewer.animate(_motion(so100), rate_hz=30)
        n_visuals = len(viewer._arm_viz.visual_model.geometryObjects)
        page_file = viewer.save_html(tmp_path / "so100.html")
    page = chromium(640, 480).new_page()
    page.goto(page_file.as_uri(), timeout=300_000)
    counted = """() => { const r = viewer.scene.getObjectByName('arm5'); if (!r) return -1; let k = 0;
        r.traverse(o => { if (o.isMesh && o.geometry.index !== null) k++; }); return k; }"""
    page.wait_for_function(f"() => ({counted})() >= {n_visuals}", timeout=300_000)
    flat = page.evaluate(
        "() => { let f = 0; viewer.scene.getObjectByName('arm5').traverse("
        "o => { if (o.isMesh && o.material.flatShading) f++; }); return f; }"
    )
    assert flat >= n_visuals  # flat shaded as the STL loader shades them
