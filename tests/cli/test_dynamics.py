"""``arm5 torque``, ``arm5 payload``, ``arm5 size-servos``: numbers checked against the library's own
independent parts (holding checks, gravity), exit codes for stalls and bad input."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.cli import main
from arm5_pin.description.servos import catalogue
from arm5_pin.dynamics.check import check_pose, check_torque
from arm5_pin.trajectory import plan_move

OUT = [90.0, 0.0, 0.0, 0.0, 90.0]


@pytest.fixture
def servo_toml(tmp_path: Path) -> Path:
    text = resources.files("arm5_pin").joinpath("data/arm5.toml").read_text("utf-8")
    text += "\n[power]\nvoltage_v = 4.8\ncurrent_a = 5.0\n"
    for i in range(1, 6):
        text += f'\n[servos.joint{i}]\nmodel = "MG996R"\n'
    path = tmp_path / "arm.toml"
    path.write_text(text)
    return path


def test_torque_at_a_pose(servo_toml: Path, capsys) -> None:
    assert main(["torque", "--arm", str(servo_toml), "--deg", *map(str, OUT), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    arm = Arm.from_file(servo_toml)
    g = arm.gravity_torque(np.radians(OUT))
    np.testing.assert_allclose([j["torque_nm"] for j in out["joints"]], g, atol=1e-12)
    assert out["ok"] and out["worst_joint"] == "joint2"
    assert out["margin"] == pytest.approx(check_pose(arm, np.radians(OUT)).margin)
    assert main(["torque", "--arm", str(servo_toml), "--deg", *map(str, OUT), "--payload", "0.1"]) == 1
    text = capsys.readouterr().out
    assert "joint2 (MG996R) would stall" in text and "payload 0.1 kg" in text and "1.0332" in text


def test_torque_along_a_csv(servo_toml: Path, tmp_path: Path, capsys) -> None:
    arm = Arm.from_file(servo_toml)
    q0, q1 = np.radians([90.0, 90.0, 0.0, 90.0, 90.0]), np.radians([30.0, 40.0, 30.0, -30.0, 10.0])
    traj = plan_move(q0, q1, arm=arm, torque_check=False)  # too fast for the shoulder's torque-speed line
    csv = traj.to_csv(tmp_path / "move.csv", rate_hz=500.0, joint_names=arm.joint_names)
    assert main(["torque", "--arm", str(servo_toml), "--csv", str(csv), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    ref = check_torque(arm, traj)
    assert not ref.success and out["worst_joint"] == ref.worst_joint == "joint2"
    assert out["margin"] == pytest.approx(ref.margin, abs=0.02)
    peaks = np.array([j["peak_torque_nm"] for j in out["joints"]])
    np.testing.assert_allclose(peaks, np.abs(ref.torque).max(axis=0), rtol=0.03, atol=5e-3)
    assert out["peak_supply_current_a"] == pytest.approx(ref.peak_supply_current, rel=0.03)
    assert main(["torque", "--arm", str(servo_toml), "--csv", str(csv), "0", "0", "0", "0", "0"]) == 2
    assert "not both" in capsys.readouterr().err


def test_payload_reach_table_and_plot(servo_toml: Path, tmp_path: Path, capsys) -> None:
    png = tmp_path / "pr.png"
    args = ["payload", "--arm", str(servo_toml), "--samples", "3000", "--bins", "6"]
    assert main([*args, "--json", "--png", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert png.stat().st_size > 5000
    arm = Arm.from_file(servo_toml)
    payloads = [p for p in out["payload_kg"] if p is not None]
    assert len(payloads) >= 5 and payloads[-1] < payloads[0]  # less at full reach
    for p, q in zip(out["payload_kg"], out["q_rad"], strict=True):
        if p is None or p > 5.0:
            continue
        arm.set_payload(0.98 * p)
        assert check_pose(arm, q).stalls is False
        arm.set_payload(1.02 * p)
        assert check_pose(arm, q).stalls
    assert main(args) == 0
    assert "payload g" in capsys.readouterr().out
    assert main(["payload"]) == 2  # the paper's arm names no servo models
    assert "servo models" in capsys.readouterr().err


def test_the_workspace_coloured_by_the_holding_margin(servo_toml: Path, tmp_path: Path, capsys) -> None:
    from arm5_pin.dynamics.capacity import holding_margin, margin_workspace

    arm = Arm.from_file(servo_toml)
    mw = margin_workspace(arm, samples=2000, seed=3)
    # each sample's margin is the holding check's own, on its own configuration
    for k in (0, 7, 1999):
        assert mw.margin[k] == pytest.approx(check_pose(arm, mw.workspace.q[k]).margin, abs=1e-12)
    assert 0.0 < mw.holdable <= 1.0
    arm.set_payload(0.1)
    heavy = margin_workspace(arm, samples=2000, seed=3)
    assert heavy.holdable < mw.holdable and heavy.margin.min() < mw.margin.min()
    assert holding_margin(arm, np.radians(OUT)) == pytest.approx(check_pose(arm, np.radians(OUT)).margin)
    out = tmp_path / "ws"
    args = ["payload", "--arm", str(servo_toml), "--samples", "2000", "--bins", "4", "--seed", "3"]
    assert main([*args, "--workspace", str(out), "--payload", "0.1", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)["workspace"]
    assert res["payload_kg"] == 0.1 and res["holdable_fraction"] == pytest.approx(heavy.holdable)
    assert res["worst_margin"] == pytest.approx(float(heavy.margin.min()))
    for name in ("margin_side.png", "margin_top.png"):
        assert (out / name).stat().st_size > 5000
    assert main([*args, "--workspace", str(out)]) == 0
    assert "every servo holds in" in capsys.readouterr().out
    assert main([*args, "--payload", "0.1"]) == 2  # a payload without the plot it applies to
    assert "--workspace" in capsys.readouterr().err
    from arm5_pin.exceptions import InputError

    with pytest.raises(InputError, match="servo models"):
        margin_workspace(Arm.default(), samples=10)


def test_size_servos(capsys) -> None:
    assert main(["size-servos", "--payload", "0.1", "--samples", "3000", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    arm = Arm.default()
    arm.set_payload(0.1)
    options = sorted((e.at(e.points[0][0]).stall_torque, n) for n, e in catalogue().items())
    for j, c in enumerate(out):
        held = abs(arm.gravity_torque(np.array(c["q_rad"]))[j])
        assert c["torque_nm"] == pytest.approx(held, abs=1e-12)
        assert c["stall_torque_nm"] >= held
        weaker = [s for s, _ in options if s < c["stall_torque_nm"]]
        assert not weaker or max(weaker) < held
    assert out[1]["servo"] not in ("SG90", "MG90S")  # the shoulder needs a strong one
    assert main(["size-servos", "--payload", "5", "--samples", "500"]) == 1
    assert "none strong enough" in capsys.readouterr().out
    assert main(["size-servos", "--payload", "-1"]) == 2
    assert "payload_kg" in capsys.readouterr().err


def test_info_states_estimated_inertials_and_servo_models(servo_toml: Path, capsys) -> None:
    assert main(["info"]) == 0
    text = capsys.readouterr().out
    assert "inertials: an ESTIMATE for joint1, joint2, joint3, joint4, joint5" in text
    assert "servo models: none" in text
    assert main(["info", "--arm", str(servo_toml), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert [j["inertial"] for j in info["joints"]] == ["estimate"] * 5
    assert info["joints"][1]["servo_model"] == "MG996R at 4.8 V" and info["supply"]["current_a"] == 5.0
