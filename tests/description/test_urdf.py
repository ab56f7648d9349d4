"""The generated URDF: up to date, loadable by Pinocchio, yourdfpy and urdfdom, well formed."""

from __future__ import annotations

import io
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from arm5_pin import ArmParams
from arm5_pin.description.urdf import fmt, rpy_from_matrix, urdf_from_params

ROOT = Path(__file__).parents[2]
COMMITTED = ROOT / "urdf" / "arm5.urdf"


@pytest.fixture(scope="module")
def text() -> str:
    return urdf_from_params(ArmParams.default())


def test_committed_urdf_is_up_to_date(text: str) -> None:
    assert COMMITTED.read_text() == text, "urdf/arm5.urdf is out of date: run `make urdf`"


def test_generation_is_deterministic(text: str) -> None:
    assert urdf_from_params(ArmParams.default()) == text


def test_structure(text: str) -> None:
    root = ET.fromstring(text)
    links = [e.get("name") for e in root.findall("link")]
    assert links == ["base_link", "link1", "link2", "link3", "link4", "link5", "tool0"]
    joints = root.findall("joint")
    assert [j.get("name") for j in joints] == ["joint1", "joint2", "joint3", "joint4", "joint5", "tool0_fixed"]
    p = ArmParams.default()
    for j, spec in zip(joints[:5], p.joints, strict=True):
        assert j.get("type") == "revolute"
        assert j.find("axis").get("xyz") == "0 0 1"
        lim = j.find("limit")
        assert float(lim.get("lower")) == spec.limits.lower
        assert float(lim.get("upper")) == spec.limits.upper
        assert float(lim.get("velocity")) == spec.limits.velocity
        assert float(lim.get("effort")) > 0
    assert joints[-1].get("type") == "fixed"
    assert "np.float64" not in text and "nan" not in text.lower()
    # every moving link has a visual, a collision and a positive-definite inertia
    colours = set()
    for link in root.findall("link")[1:-1]:
        assert link.find("visual") is not None and link.find("collision") is not None
        colours.add(link.find("visual/material").get("name"))
        i = link.find("inertial/inertia")
        I = np.array(
            [[float(i.get(f"i{a}{b}" if f"i{a}{b}" in i.attrib else f"i{b}{a}")) for b in "xyz"] for a in "xyz"]
        )
        assert np.all(np.linalg.eigvalsh(I) > 0)
        assert float(link.find("inertial/mass").get("value")) > 0
    assert len(colours) == 5


def test_loads_in_pinocchio(text: str) -> None:
    model = pin.buildModelFromXML(text)
    assert model.nq == 5
    assert [model.names[i] for i in range(1, 6)] == [f"joint{i}" for i in range(1, 6)]
    geom = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL)
    assert geom.ngeoms >= 5


def test_loads_in_yourdfpy(text: str) -> None:
    robot = yourdfpy.URDF.load(io.StringIO(text), load_meshes=False)
    assert robot.validate()
    assert robot.actuated_joint_names == [f"joint{i}" for i in range(1, 6)]


def test_passes_check_urdf(tmp_path: Path, text: str) -> None:
    exe = shutil.which("check_urdf")
    assert exe, "check_urdf is installed by scripts/setup-system.sh (liburdfdom-tools)"
    path = tmp_path / "arm5.urdf"
    path.write_text(text)
    out = subprocess.run([exe, str(path)], capture_output=True, text=True, check=True).stdout
    assert "Successfully Parsed XML" in out
    assert "root Link: base_link" in out


def test_float_format() -> None:
    assert fmt(np.float64(0.1)) == "0.1"
    assert fmt(-0.0) == "0"
    assert fmt(1e-20) == "1e-20"
    assert fmt(np.pi) == repr(np.pi)


def test_rpy_round_trip(rng: np.random.Generator) -> None:
    for rpy in rng.uniform(-1.5, 1.5, size=(100, 3)):
        R = pin.rpy.rpyToMatrix(*rpy)
        np.testing.assert_allclose(pin.rpy.rpyToMatrix(*rpy_from_matrix(R)), R, atol=1e-14)
    R = pin.rpy.rpyToMatrix(0.3, np.pi / 2, -0.2)  # gimbal lock
    np.testing.assert_allclose(pin.rpy.rpyToMatrix(*rpy_from_matrix(R)), R, atol=1e-12)


def test_theta_offset_goes_into_the_joint_origin(rng: np.random.Generator) -> None:
    import dataclasses

    from arm5_pin import Arm
    from arm5_pin.kinematics.dh import dh_fk

    p = ArmParams.default()
    joints = tuple(
        dataclasses.replace(j, dh=dataclasses.replace(j.dh, theta_offset=0.3 * (i + 1))) for i, j in enumerate(p.joints)
    )
    p = dataclasses.replace(p, joints=joints)
    arm = Arm(p)
    Q = rng.uniform(-3, 3, size=(200, 5))
    np.testing.assert_allclose(arm.fk(Q), dh_fk(p.dh_table, Q), atol=1e-14)
