"""The viewer in a real browser: Debian's chromium, headless, driven by Playwright.

Each test reads the three.js scene of the page (named objects, visible meshes, the tool's
pose) and counts pixels of the links' colours in a screenshot. Screenshots and pages are
kept in ``out/test-artifacts/``. A missing chromium is an error here (``make setup``
installs it), never a skip.
"""

from __future__ import annotations

import io
import shutil
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from PIL import Image

from arm5_pin.viz import ArmViewer, ExportError, render_png

ARTEFACTS = Path(__file__).resolve().parents[2] / "out" / "test-artifacts"
Q0 = np.radians([30.0, 60.0, -30.0, -30.0, 45.0])
Q1 = np.radians([-40.0, 100.0, -60.0, 20.0, -90.0])
SIZE = (800, 600)

#: Hue windows (degrees) of the links' colours (urdf.COLOURS) under meshcat's shading. The
#: blue link4 is left out: the background is blue too.
LINK_HUES = {
    "link1 red": (0.0, 14.0),
    "link2 orange": (30.0, 48.0),
    "link3 green": (115.0, 140.0),
    "link5 purple": (270.0, 292.0),
}

MESHES_JS = """(root) => {
    viewer.scene.updateMatrixWorld(true);
    const r = viewer.scene.getObjectByName(root);
    if (!r) return null;
    const names = [];
    viewer.scene.traverseVisible(o => {
        if (!o.isMesh) return;
        let name = "";                       // meshcat names the node that holds the mesh
        for (let p = o; p && !name; p = p.parent) name = p.name;
        for (let p = o; p; p = p.parent) { if (p === r) { names.push(name); return; } }
    });
    return names;
}"""

POSE_JS = """(name) => {
    viewer.scene.updateMatrixWorld(true);
    const o = viewer.scene.getObjectByName(name);
    const root = viewer.scene.getObjectByName("meshcat");
    if (!o || !root) return null;
    return {object: Array.from(o.matrixWorld.elements), root: Array.from(root.matrixWorld.elements)};
}"""


@pytest.fixture(scope="module")
def page(chromium):
    """One headless chromium for the module (fresh profile), one page of 800 x 600 px."""
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    return chromium(*SIZE).new_page()


def colour_pixels(png: bytes) -> dict[str, int]:
    """Number of pixels in each link's hue window (saturated, not dark)."""
    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float) / 255.0
    hsv = _hsv(rgb)
    hue, sat, val = hsv[..., 0] * 360.0, hsv[..., 1], hsv[..., 2]
    ok = (sat > 0.45) & (val > 0.3)
    return {name: int(np.count_nonzero(ok & (hue >= lo) & (hue <= hi))) for name, (lo, hi) in LINK_HUES.items()}


def _hsv(rgb: np.ndarray) -> np.ndarray:
    """Vectorised RGB -> HSV, all in [0, 1] (colorsys's formulas)."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    mx, mn = rgb.max(axis=-1), rgb.min(axis=-1)
    d = np.where(mx > mn, mx - mn, 1.0)
    h = np.where(mx == r, (g - b) / d, np.where(mx == g, 2.0 + (b - r) / d, 4.0 + (r - g) / d))
    h = np.where(mx > mn, (h / 6.0) % 1.0, 0.0)
    s = np.where(mx > 0, (mx - mn) / np.where(mx > 0, mx, 1.0), 0.0)
    return np.stack([h, s, mx], axis=-1)


def tool_position(page) -> np.ndarray:
    """Position (m, base_link) of the page's ``tool0`` marker."""
    poses = page.evaluate(POSE_JS, "tool0")
    assert poses is not None, "no tool0 in the scene"
    M_obj = np.array(poses["object"]).reshape(4, 4).T  # three.js stores column-major
    M_root = np.array(poses["root"]).reshape(4, 4).T
    return (np.linalg.inv(M_root) @ M_obj)[:3, 3]


def wait_meshes(page, root: str, count: int) -> list[str]:
    page.wait_for_function(
        f"(n) => {{ const m = ({MESHES_JS})('{root}'); return m && m.length === n; }}", arg=count, timeout=30_000
    )
    return page.evaluate(MESHES_JS, root)


def geometry_names(viewer: ArmViewer) -> set[str]:
    return {g.name for g in viewer._arm_viz.visual_model.geometryObjects}


def test_live_viewer_renders_the_arm(arm, page):
    with ArmViewer(arm, q=Q0) as viewer:
        page.goto(viewer.url)
        names = geometry_names(viewer)
        meshes = wait_meshes(page, "arm5", len(names) + 1)  # + the tool marker
        assert set(meshes) == names | {"tool0"}
        assert {"link1_0", "link2_0", "link3_0", "link4_0", "link5_0"} <= set(meshes)
        np.testing.assert_allclose(tool_position(page), arm.fk(Q0)[:3, 3], atol=1e-5)

        # the browser's connection is to 127.0.0.1, and the server still listens there only
        conns = psutil.Process(viewer.server.pid).net_connections(kind="inet")
        assert {c.laddr.ip for c in conns} == {"127.0.0.1"}
        assert any(c.status == psutil.CONN_ESTABLISHED for c in conns)

        shot = page.screenshot(path=str(ARTEFACTS / "live-arm.png"))
        visible = colour_pixels(shot)
        assert all(n > 150 for n in visible.values()), visible

        # a new pose reaches the page
        viewer.show(Q1)
        end = time.monotonic() + 10.0
        while not np.allclose(tool_position(page), arm.fk(Q1)[:3, 3], atol=1e-5) and time.monotonic() < end:
            page.wait_for_timeout(50)
        np.testing.assert_allclose(tool_position(page), arm.fk(Q1)[:3, 3], atol=1e-5)

        # planned arm (ghost) and DH frames appear on request
        viewer.show_planned(Q0)
        assert set(wait_meshes(page, "arm5_planned", len(names))) == names
        viewer.show_frames(True)
        page.wait_for_function(
            """() => {
            let n = 0;
            const f = viewer.scene.getObjectByName("arm5_frames");
            if (!f) return false;
            f.traverseVisible(o => { if (o.isLineSegments) n++; });
            return n === 6; }""",
            timeout=30_000,
        )
        viewer.show_planned(None)
        viewer.show_frames(False)
        wait_meshes(page, "arm5_planned", 0)

        # hiding the arm removes its colours from the picture
        viewer.set_arm_visible(False)
        wait_meshes(page, "arm5", 0)
        page.wait_for_timeout(300)
        hidden = colour_pixels(page.screenshot(path=str(ARTEFACTS / "live-arm-hidden.png")))
        assert all(n < 20 for n in hidden.values()), hidden


def test_static_page_plays_the_animation_and_ends_at_the_final_pose(arm, page, tmp_path):
    t = np.linspace(0.0, 1.6, 9)
    s = (t / t[-1])[:, None]
    Q = Q0 + s * (Q1 - Q0)
    with ArmViewer(arm, q=Q0) as viewer:
        duration = viewer.animate((t, Q), rate_hz=20)
        path = viewer.save_html(tmp_path / "motion.html")
        names = geometry_names(viewer)
    shutil.copyfile(path, ARTEFACTS / "motion.html")
    assert duration == pytest.approx(1.6)

    page.goto(path.as_uri())  # no server runs now
    wait_meshes(page, "arm5", len(names) + 1)
    page.wait_for_function("() => viewer.animator && viewer.animator.duration > 0", timeout=30_000)
    assert page.evaluate("viewer.animator.duration") == pytest.approx(1.6, abs=1e-6)

    # it plays by itself once and stays at the final pose
    page.wait_for_function("() => viewer.animator.playing === false && viewer.animator.time > 0", timeout=30_000)
    np.testing.assert_allclose(tool_position(page), arm.fk(Q1)[:3, 3], atol=1e-5)

    def seek(time_s: float) -> np.ndarray:
        page.evaluate("(t) => { viewer.animator.pause(); viewer.animator.seek(t); }", time_s)
        return tool_position(page)

    np.testing.assert_allclose(seek(0.0), arm.fk(Q0)[:3, 3], atol=1e-5)
    t_mid = float(np.arange(0.0, 1.6, 1 / 20)[13])  # a sample time of the animation
    q_mid = Q0 + (t_mid / 1.6) * (Q1 - Q0)
    np.testing.assert_allclose(seek(t_mid), arm.fk(q_mid)[:3, 3], atol=1e-5)
    np.testing.assert_allclose(seek(1.6), arm.fk(Q1)[:3, 3], atol=1e-5)
    page.wait_for_timeout(200)
    pixels = colour_pixels(page.screenshot(path=str(ARTEFACTS / "motion-end.png")))
    assert all(n > 150 for n in pixels.values()), pixels


def test_render_png(arm, tmp_path):
    out = render_png(arm, Q0, tmp_path / "new" / "folder" / "render.png", width=640, height=480)  # folders made
    shutil.copyfile(out, ARTEFACTS / "render.png")
    png = out.read_bytes()
    assert Image.open(io.BytesIO(png)).size == (640, 480)
    pixels = colour_pixels(png)
    assert all(n > 100 for n in pixels.values()), pixels
    (tmp_path / "a_file").write_text("")
    with pytest.raises(ExportError, match="cannot write"):
        render_png(arm, Q0, tmp_path / "a_file" / "render.png")
