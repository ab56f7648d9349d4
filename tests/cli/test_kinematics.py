"""`arm5 urdf|check|fk|jacobian|velocity`: output, JSON keys and units, and one-line errors."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.cli import main
from arm5_pin.kinematics.dh import paper_jacobian

ROOT = Path(__file__).parents[2]


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse usage errors
        code = int(exc.code)
    out, err = capsys.readouterr()
    return code, out, err


def test_fk_json_in_degrees(capsys: pytest.CaptureFixture[str], arm: Arm) -> None:
    code, out, _ = run(capsys, "fk", "0", "90", "0", "90", "0", "--deg", "--json")
    assert code == 0
    data = json.loads(out)
    np.testing.assert_allclose(data["position_m"], [0, 0, 0.46], atol=1e-12)
    assert np.array(data["rotation"]).shape == (3, 3)
    np.testing.assert_allclose(data["q_rad"], np.radians([0, 90, 0, 90, 0]))


def test_fk_frames_text(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "fk", "0", "0", "0", "0", "0", "--frames")
    assert code == 0
    for name in ("base_link", "link1", "link5", "tool0"):
        assert f"{name}: position [m]" in out
    assert "tool0: position [m] = (0.205000, 0.000000, -0.045000)" in out


def test_fk_frames_json(capsys: pytest.CaptureFixture[str], arm: Arm) -> None:
    code, out, _ = run(capsys, "fk", "0.1", "0.2", "0.3", "0.4", "0.5", "--frames", "--json")
    frames = json.loads(out)["frames"]
    assert list(frames) == arm.link_frames
    np.testing.assert_allclose(frames["link3"]["position_m"], arm.frame_pose([0.1, 0.2, 0.3, 0.4, 0.5], "link3")[:3, 3])


@pytest.mark.parametrize("reference", ["world_aligned", "local", "world"])
def test_jacobian_json(capsys: pytest.CaptureFixture[str], arm: Arm, reference: str) -> None:
    q = [0.3, 1.0, -0.4, 0.2, 1.1]
    code, out, _ = run(capsys, "jacobian", *map(str, q), "--reference", reference, "--json")
    assert code == 0
    data = json.loads(out)
    np.testing.assert_allclose(data["jacobian"], arm.jacobian(q, reference), atol=1e-15)
    if reference == "world_aligned":
        np.testing.assert_allclose(data["jacobian"], paper_jacobian(np.array(q)), atol=1e-14)


def test_velocity_json_keys_and_units(capsys: pytest.CaptureFixture[str], arm: Arm) -> None:
    code, out, _ = run(capsys, "velocity", "30", "60", "-30", "20", "90", "--deg", "--qd", *["20"] * 5, "--json")
    assert code == 0
    data = json.loads(out)
    q, qd = np.radians([30, 60, -30, 20, 90]), np.radians([20] * 5)
    v, w = arm.velocity(q, qd)
    np.testing.assert_allclose(data["linear_velocity"], v)  # m/s
    np.testing.assert_allclose(data["angular_velocity"], w)  # rad/s


def test_velocity_text(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "velocity", "0", "1", "0", "0", "0", "--qd", "1", "0", "0", "0", "0")
    assert code == 0 and "linear velocity  [m/s]" in out and "angular velocity [rad/s]" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["fk", "1", "2", "3"], "arm5 fk: error: q: expected 5 joint values, got 3"),
        (["fk", "1", "2", "3", "4", "nan"], "arm5 fk: error: q: entry 4 is nan"),
        (["fk", "1", "2", "3", "4", "x"], "arm5 fk: error: argument Q: invalid float value: 'x'"),
        (
            ["velocity", "0", "0", "0", "0", "0", "--qd", "1"],
            "arm5 velocity: error: qd: expected 5 joint values, got 1",
        ),
        (["jacobian", "0", "0", "0", "0", "0", "--reference", "tool"], "argument --reference: invalid choice"),
        (["check", "--samples", "0"], "arm5 check: error: --samples: must be at least 1, got 0"),
        (
            ["fk", "0", "0", "0", "0", "0", "--params", "/nonexistent.toml"],
            "arm5 fk: error: /nonexistent.toml: <file>: cannot read",
        ),
        (["teleport"], "invalid choice: 'teleport'"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    assert message in err
    assert len(err.strip().splitlines()) <= 3 if "invalid choice" in message else len(err.strip().splitlines()) == 1


def test_urdf_command_writes_the_committed_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "sub" / "arm5.urdf"
    code, _, err = run(capsys, "urdf", "-o", str(path))
    assert code == 0 and "wrote" in err
    assert path.read_text() == (ROOT / "urdf" / "arm5.urdf").read_text()
    code, out, _ = run(capsys, "urdf")
    assert out == path.read_text()


def test_check_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "check", "--samples", "200", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["ok"] is True and data["samples"] == 200
    assert all(c["error"] <= 1e-9 for c in data["comparisons"])


def test_check_fails_over_tolerance(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    """`arm5 check` exits 1 and says FAIL when the model disagrees with its description."""
    import arm5_pin.cli.kinematics as kin

    def broken_arm(args: object) -> Arm:
        arm = Arm.default()
        arm.model.jointPlacements[3].translation[0] += 1e-6  # 1 um off in a2
        arm.data = arm.model.createData()
        return arm

    monkeypatch.setattr(kin, "load_arm", broken_arm)
    code, out, _ = run(capsys, "check", "--samples", "50")
    assert code == 1
    assert "FAIL" in out and "SOME COMPARISONS FAILED" in out


def test_console_script_runs() -> None:
    exe = shutil.which("arm5", path=str(Path(sys.executable).parent))
    assert exe, "the arm5 console script is installed by `pip install -e .`"
    done = subprocess.run([exe, "fk", "0", "0", "0", "0", "0", "--json"], capture_output=True, text=True, check=True)
    assert json.loads(done.stdout)["position_m"] == pytest.approx([0.205, 0.0, -0.045])
    done = subprocess.run([exe, "fk"], capture_output=True, text=True)
    assert done.returncode == 2
