"""`arm5 init` (the packaged description with its comments) and `arm5 info` (joints, limits and
where each came from, frames)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from arm5_pin import ArmParams
from arm5_pin.cli import main
from arm5_pin.cli.arm import template_text

ROOT = Path(__file__).parents[2]
PACKAGED = ROOT / "src/arm5_pin/data/arm5.toml"
ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
SO100 = ROBOTS / "so_arm_description/urdf/so100.urdf"


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as exc:
        code = int(exc.code)
    out, err = capsys.readouterr()
    return code, out, err


def test_init_writes_the_packaged_description_with_its_comments(capsys, tmp_path: Path) -> None:
    out = tmp_path / "arms" / "my_arm.toml"
    code, text, _ = run(capsys, "init", str(out))
    assert code == 0 and f"wrote {out}" in text
    assert out.read_text() == PACKAGED.read_text() == template_text()
    assert "# DH convention" in out.read_text()  # the comments came along
    assert ArmParams.load(out).joints == ArmParams.default().joints


def test_init_refuses_to_overwrite_without_force(capsys, tmp_path: Path) -> None:
    out = tmp_path / "my_arm.toml"
    out.write_text("# mine\n")
    code, _, err = run(capsys, "init", str(out))
    assert code == 2 and "exists already; pass --force to overwrite it" in err
    assert out.read_text() == "# mine\n"
    assert run(capsys, "init", str(out), "--force")[0] == 0
    assert out.read_text() == PACKAGED.read_text()
    code, _, err = run(capsys, "init", "")
    assert code == 2 and "FILE.toml: an empty file name" in err
    code, _, err = run(capsys, "init", str(tmp_path))
    assert code == 2 and "exists already" in err  # a folder is not overwritten either


@pytest.mark.slow
def test_init_from_a_built_wheel_outside_the_repository(tmp_path: Path, built_wheel: Path) -> None:
    """The wheel carries the description: built, unpacked into a folder of its own, run from elsewhere."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    wheel = built_wheel
    target = tmp_path / "site"
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(target)
    work = tmp_path / "work"
    work.mkdir()
    env["PYTHONPATH"] = str(target)
    proc = subprocess.run(
        [sys.executable, "-m", "arm5_pin", "init", "my_arm.toml"], cwd=work, env=env, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    check = subprocess.run(
        [sys.executable, "-c", "import arm5_pin; print(arm5_pin.__file__)"],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
    )
    assert check.stdout.strip().startswith(str(target))  # the wheel's copy ran
    assert (work / "my_arm.toml").read_text() == PACKAGED.read_text()


def test_info_of_the_paper_arm(capsys) -> None:
    code, out, _ = run(capsys, "info")
    assert code == 0
    lines = out.splitlines()
    assert lines[0] == "arm5: 5 joints from DH rows"
    rows = [ln for ln in lines if ln[:1].isdigit()]
    assert [r.split()[1] for r in rows] == ["joint1", "joint2", "joint3", "joint4", "joint5"]
    assert "-90.00 deg [description]" in rows[2] and "20 rad/s^2 [description]" in rows[2]
    assert "base frame: base_link" in out and "tool frame: tool0" in out
    assert "servo calibration: every joint (pins 2, 3, 5, 6, 7)" in out


def test_info_names_where_each_value_came_from(capsys, tmp_path: Path) -> None:
    desc = tmp_path / "so100.toml"
    desc.write_text(
        f"""
[arm]
name = "my_so100"

[urdf]
file = "{SO100}"
tip = "gripper"
locked = {{ gripper = 0.0 }}

[limits.shoulder_pan]
lower_deg = -90.0
acceleration_rad_s2 = 3.0

[tool]
xyz_m = [0.0, -0.1, 0.0]
"""
    )
    code, out, _ = run(capsys, "info", "--arm", str(desc), "--json")
    assert code == 0
    info = json.loads(out)
    pan, lift = info["joints"][0], info["joints"][1]
    assert [j["name"] for j in info["joints"]] == [
        "shoulder_pan",
        "shoulder_lift",
        "elbow_flex",
        "wrist_flex",
        "wrist_roll",
    ]
    assert pan["origin"] == {
        "lower": "description",
        "upper": "URDF",
        "velocity": "URDF",
        "acceleration": "description",
        "effort": "URDF",
    }
    assert pan["lower"] == pytest.approx(-1.5707963267948966) and pan["acceleration"] == 3.0
    assert lift["origin"]["acceleration"] == "default" and lift["acceleration"] == pytest.approx(4 * lift["velocity"])
    frames = info["frames"]
    assert frames["base"] == {"name": "base", "from": "the URDF's root link"}
    assert frames["tip"] == {"name": "gripper", "from": "given as tip"}
    assert frames["tool"]["name"] == "tcp" and frames["tool"]["from"] == "the description's [tool] offset"
    assert info["locked"] == {"gripper": 0.0} and info["servos"] is False
    code, out, _ = run(capsys, "info", "--arm", str(desc))
    assert "-90.00 deg [description]" in out and "4 rad/s^2 [default]" in out
    assert "tool frame: tcp (the description's [tool] offset, xyz [0.0, -0.1, 0.0] m" in out


def test_info_of_a_urdf_with_defaults(capsys, tmp_path: Path) -> None:
    path = tmp_path / "two.urdf"
    path.write_text(
        """<robot name="two"><link name="base"/><link name="a"/><link name="b"/>
<joint name="spin" type="continuous"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/></joint>
<joint name="lift" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/>
<limit lower="-1" upper="1" velocity="2" effort="3"/></joint></robot>"""
    )
    code, out, _ = run(capsys, "info", "--arm", str(path), "--json")
    assert code == 0
    spin, lift = json.loads(out)["joints"]
    assert spin["origin"] == {k: "default" for k in ("lower", "upper", "velocity", "acceleration", "effort")}
    assert lift["origin"] == {
        "lower": "URDF",
        "upper": "URDF",
        "velocity": "URDF",
        "acceleration": "default",
        "effort": "URDF",
    }
    code, out, _ = run(capsys, "info", "--arm", str(path))
    assert "default: spin: no velocity limit, using 1 rad/s" in out
    assert "tip frame:  b (the URDF's only leaf link)" in out


@pytest.mark.parametrize("speed", ["1e-300", "1e-7"])
def test_plan_speed_that_scales_the_limits_out_of_range_is_named(capsys, tmp_path: Path, speed: str) -> None:
    argv = ["plan", "--from", "90", "90", "0", "0", "90", "--to", "30", "60", "-30", "-30", "45", "--deg"]
    code, _, err = run(capsys, *argv, "--speed", speed, "--out", str(tmp_path / "plan"))
    assert code == 2 and err.startswith(f"arm5 plan: error: --speed: {float(speed):g} scales the velocity limit")
    assert "Traceback" not in err


def test_a_urdf_whose_meshes_are_elsewhere_loads_with_ignore_meshes(capsys, tmp_path: Path) -> None:
    path = tmp_path / "arm.urdf"
    path.write_text(
        """<robot name="one"><link name="base"><visual><geometry><mesh filename="package://gone/base.stl"/>
</geometry></visual></link><link name="a"/><link name="b"/>
<joint name="spin" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
<limit lower="-1" upper="1" velocity="2" effort="3"/></joint>
<joint name="lift" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
<limit lower="-1" upper="1" velocity="2" effort="3"/></joint></robot>"""
    )
    code, _, err = run(capsys, "info", "--arm", str(path))
    assert code == 2 and "link 'base' <visual>: mesh file 'package://gone/base.stl' not found" in err
    code, out, _ = run(capsys, "info", "--arm", str(path), "--ignore-meshes")
    assert code == 0 and "meshes not found (1): package://gone/base.stl" in out
    assert run(capsys, "dh", str(path), "--json")[0] in (0, 1)  # the DH table needs no meshes
    code, _, err = run(capsys, "info", "--ignore-meshes")
    assert code == 2 and "--ignore-meshes: only with a URDF file as --arm" in err
