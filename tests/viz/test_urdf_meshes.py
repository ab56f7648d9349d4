"""The viewer with URDFs made elsewhere: their meshes (STL, DAE, OBJ) and colours, the camera framed to the arm.

The browser tests load the page in Debian's chromium (headless, software WebGL), wait until
three.js holds every visual of the arm, and compare a screenshot with the arm shown and
hidden: the arm's pixels must be there, inside the picture, and (for the SO-100's yellow
printed parts and the OBJ test arm's red) in the URDF's colours.
"""

from __future__ import annotations

import io
import sysconfig
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from arm5_pin import Arm, ParamsError
from arm5_pin.viz import ArmViewer, ViewerInputError
from arm5_pin.viz.viewer import CAMERA_OFFSET, CAMERA_REACH, view_scale

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
ARTEFACTS = Path(__file__).resolve().parents[2] / "out" / "test-artifacts"
SIZE = (640, 480)

OBJ_ARM = f"""<robot name="obj_arm">
  <material name="red"><color rgba="0.9 0.1 0.1 1"/></material>
  <link name="base"><visual><origin xyz="0 0 0.1"/>
    <geometry><mesh filename="{ROBOTS / "laikago_description/meshes/calf.obj"}" scale="1.5 1.5 1.5"/></geometry>
    <material name="red"/></visual></link>
  <link name="arm"><visual><origin xyz="0 0 0.1" rpy="0 1.5708 0"/>
    <geometry><cylinder radius="0.02" length="0.2"/></geometry><material name="red"/></visual></link>
  <joint name="turn" type="continuous"><parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.25"/><axis xyz="0 0 1"/></joint>
</robot>
"""


def arms() -> dict[str, tuple[Arm, str]]:
    """name -> (arm, the mesh format it uses)."""
    return {
        "ur5": (Arm.from_urdf(ROBOTS / "ur_description/urdf/ur5_robot.urdf", tip="tool0"), ".dae"),
        "panda": (Arm.from_urdf(ROBOTS / "panda_description/urdf/panda.urdf", tip="panda_hand_tcp"), ".dae"),
        "so100": (
            Arm.from_urdf(ROBOTS / "so_arm_description/urdf/so100.urdf", tip="jaw"),
            ".stl",
        ),
        "obj": (Arm.from_urdf(OBJ_ARM), ".obj"),
    }


ARMS = arms()


def test_visuals_are_the_urdfs_meshes_with_their_colours() -> None:
    from arm5_pin.viz.viewer import _visual_model

    for name, (arm, ext) in ARMS.items():
        geom = _visual_model(arm)
        paths = [o.meshPath for o in geom.geometryObjects if o.meshPath]
        assert paths and any(p.lower().endswith(ext) for p in paths), name
        assert all(Path(p).is_file() for p in paths if p.lower().endswith((".stl", ".dae", ".obj")))
    so100 = _visual_model(ARMS["so100"][0])
    colours = {tuple(np.round(o.meshColor, 2)) for o in so100.geometryObjects}
    assert (1.0, 0.82, 0.12, 1.0) in colours and (0.1, 0.1, 0.1, 1.0) in colours  # printed parts, motors
    ghost = _visual_model(ARMS["ur5"][0], (0.5, 0.7, 1.0, 0.3))
    assert all(o.overrideMaterial for o in ghost.geometryObjects)  # DAE materials give way to the ghost colour


def test_camera_and_markers_scale_with_the_arm() -> None:
    assert view_scale(Arm.default()) == pytest.approx(1.0)
    ur5 = ARMS["ur5"][0]
    assert view_scale(ur5) == pytest.approx(ur5.reach / CAMERA_REACH) and view_scale(ur5) > 2.5
    with ArmViewer(ur5) as viewer:
        assert viewer.frame_names == ur5.link_frames  # no DH frames: the link frames are drawn
        viewer.show_frames(True)
        assert viewer.frames_visible


def test_missing_meshes_are_named(tmp_path: Path) -> None:
    text = OBJ_ARM.replace(str(ROBOTS / "laikago_description/meshes/calf.obj"), "package://nowhere/calf.obj")
    with pytest.raises(ParamsError, match=r"mesh file 'package://nowhere/calf.obj' not found"):
        Arm.from_urdf(text)
    arm = Arm.from_urdf(text, meshes="ignore")
    assert arm.fk(np.zeros(1)).shape == (4, 4)  # kinematics does not need the meshes
    with pytest.raises(
        ViewerInputError, match=r"1 mesh file\(s\) of the URDF not found \(package://nowhere/calf.obj\)"
    ):
        ArmViewer(arm)


MESHES_JS = """(root) => {
    const r = viewer.scene.getObjectByName(root);
    if (!r) return -1;
    let n = 0;
    r.traverseVisible(o => { if (o.isMesh) n++; });
    return n;
}"""


@pytest.fixture(scope="module")
def page(chromium):
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    return chromium(*SIZE).new_page()


def _rgb(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float) / 255.0


def _hue_pixels(rgb: np.ndarray, lo: float, hi: float) -> int:
    mx, mn = rgb.max(axis=-1), rgb.min(axis=-1)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    d = np.where(mx > mn, mx - mn, 1.0)
    h = np.where(mx == r, (g - b) / d, np.where(mx == g, 2.0 + (b - r) / d, 4.0 + (r - g) / d))
    hue = np.where(mx > mn, (h / 6.0) % 1.0, 0.0) * 360.0
    sat = np.where(mx > 0, (mx - mn) / np.where(mx > 0, mx, 1.0), 0.0)
    return int(np.count_nonzero((sat > 0.45) & (mx > 0.3) & (hue >= lo) & (hue <= hi)))


@pytest.mark.browser
@pytest.mark.slow
@pytest.mark.parametrize("name", list(ARMS))
def test_the_browser_draws_the_urdfs_meshes(name: str, page) -> None:
    arm, _ = ARMS[name]
    q = arm.clip_to_limits(arm.neutral() * 0.5 + 0.3)
    with ArmViewer(arm, q=q) as viewer:
        n_visuals = len(viewer._arm_viz.visual_model.geometryObjects)
        page.goto(viewer.url)
        page.wait_for_function(f"() => ({MESHES_JS})('arm5') >= {n_visuals + 1}", timeout=60_000)
        page.wait_for_timeout(500)
        want = float(np.linalg.norm(CAMERA_OFFSET) * view_scale(arm))
        page.wait_for_function(
            f"() => Math.abs(viewer.camera.position.length() - {want}) < {1e-3 * want}", timeout=30_000
        )  # the camera is framed to the arm's size
        shown = _rgb(page.screenshot(path=str(ARTEFACTS / f"urdf-{name}.png")))
        viewer.set_arm_visible(False)
        page.wait_for_function(f"() => ({MESHES_JS})('arm5') <= 0", timeout=30_000)
        page.wait_for_timeout(300)
        hidden = _rgb(page.screenshot(path=str(ARTEFACTS / f"urdf-{name}-hidden.png")))
    changed = np.abs(shown - hidden).max(axis=-1) > 0.08
    fraction = changed.mean()
    # the arm is in the picture, neither a speck nor overflowing it
    assert 0.01 < fraction < 0.6, fraction
    rows, cols = np.nonzero(changed)
    assert rows.min() > 0 or rows.max() < SIZE[1] - 1 or cols.min() > 0 or cols.max() < SIZE[0] - 1
    if name == "so100":
        assert _hue_pixels(shown, 38.0, 56.0) > 300  # the yellow printed parts, the URDF's colour
        assert _hue_pixels(hidden, 38.0, 56.0) < 20
    if name == "obj":
        assert _hue_pixels(shown, 0.0, 12.0) + _hue_pixels(shown, 348.0, 360.0) > 300


def test_dh_arms_of_3_4_6_7_joints_in_the_viewer() -> None:
    from arm5_pin import ArmParams

    rows = {
        3: [(0.0, 90.0, 0.12), (0.15, 0.0, 0.0), (0.1, 0.0, 0.0)],
        4: [(0.02, 90.0, 0.1), (0.12, 0.0, 0.0), (0.1, 0.0, 0.01), (0.05, -90.0, 0.0)],
        6: [
            (0.0, 90.0, 0.09),
            (-0.425, 0.0, 0.0),
            (-0.39, 0.0, 0.0),
            (0.0, 90.0, 0.11),
            (0.0, -90.0, 0.09),
            (0, 0, 0.08),
        ],
        7: [(0.0, -90.0, 0.33), (0.0, 90.0, 0.0), (0.08, 90.0, 0.32), (-0.08, -90.0, 0.0), (0.0, 90.0, 0.38)]
        + [(0.09, 90.0, 0.0), (0.0, 0.0, 0.11)],
    }
    first = None
    try:
        for n, table in rows.items():
            joints = [
                {"name": f"j{i}", "a_m": a, "alpha_deg": al, "d_m": d, "lower_deg": -120, "upper_deg": 120}
                | {"velocity_rad_s": 2.0}
                for i, (a, al, d) in enumerate(table)
            ]
            arm = Arm(ArmParams.from_dict({"arm": {"name": f"dh{n}"}, "joints": joints}))
            viewer = ArmViewer(arm) if first is None else ArmViewer(arm, zmq_url=first.zmq_url)
            first = first or viewer
            q = arm.random_configuration(rng=n)
            np.testing.assert_allclose(viewer.show(q), q)
            assert viewer.frame_names == [f"dh{i}" for i in range(n + 1)]
            viewer.show_frames(True)
            t = np.linspace(0.0, 1.0, 5)
            Q = arm.neutral() + t[:, None] * (q - arm.neutral())
            assert viewer.animate((t, Q), rate_hz=10) == pytest.approx(1.0)
            points = viewer.show_tool_path(Q)
            np.testing.assert_allclose(points[-1], arm.fk(q)[:3, 3])
            assert "<html" in viewer.static_html()[:200].lower()
            with pytest.raises(ValueError, match=f"expected shape \\({n},\\)"):
                viewer.show(np.zeros(n + 1))
            if viewer is not first:
                viewer.close()
    finally:
        if first is not None:
            first.close()
