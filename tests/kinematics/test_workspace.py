"""Workspace sampling: within the limits and the reach bound, agreeing with Pinocchio; plots."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from arm5_pin import Arm, ArmParams
from arm5_pin.cli import main
from arm5_pin.kinematics.dh import dh_jacobian
from arm5_pin.kinematics.workspace import Workspace, plot_workspace, sample_workspace


@pytest.fixture(scope="module")
def ws() -> Workspace:
    return sample_workspace(samples=40_000, seed=1)


def test_samples_within_limits_and_reach(ws, arm) -> None:
    assert ws.route == "closed form"
    assert np.all(arm.within_limits(ws.q))
    assert ws.reach <= arm.params.reach + 1e-12
    assert ws.reach > 0.95 * arm.params.reach  # nearly stretched configurations are drawn
    z0, z1 = ws.z_range
    assert -arm.params.reach < z0 < 0.0 < z1 <= arm.params.reach + 1e-12
    assert np.all(ws.points[:, 1] >= -arm.params.reach)


def test_points_and_manipulability_agree_with_pinocchio(ws, arm) -> None:
    idx = np.arange(0, ws.samples, 997)
    assert np.allclose(ws.points[idx], arm.fk(ws.q[idx])[:, :3, 3], atol=1e-12)
    assert np.allclose(
        ws.manipulability[idx], arm.manipulability(ws.q[idx], kind="translational"), rtol=1e-9, atol=1e-15
    )
    k = int(np.argmax(ws.manipulability))
    assert ws.max_manipulability == pytest.approx(float(arm.manipulability(ws.q_at_max, "translational")))
    assert np.array_equal(ws.q_at_max, ws.q[k])


def test_generic_dh_route_agrees_with_pinocchio() -> None:
    base = ArmParams.default()
    joints = list(base.joints)
    joints[1] = dataclasses.replace(joints[1], dh=dataclasses.replace(joints[1].dh, d=0.03, theta_offset=0.2))
    params = dataclasses.replace(base, joints=tuple(joints))
    other = Arm(params)
    ws = sample_workspace(params, samples=2000, seed=2)
    assert ws.route == "DH product"
    assert np.allclose(ws.points, other.fk(ws.q)[:, :3, 3], atol=1e-12)
    T, J = dh_jacobian(params.dh_table, ws.q[:50])
    assert np.allclose(J, other.jacobian(ws.q[:50]), atol=1e-12)
    assert np.allclose(ws.manipulability[:50], other.manipulability(ws.q[:50], "translational"), atol=1e-14)
    assert not ws.planar  # d2 moves the tool out of joint 1's plane
    assert ws.revolution_volume is None and ws.volume == ws.voxel_volume


def _box(signs: tuple[int, ...], n: int = 200_000) -> Workspace:
    """Points filling r in [0.1, 0.2] m (each sign given), z in [0, 0.1] m, theta1 in [0, pi]."""
    rng = np.random.default_rng(0)
    t1 = rng.uniform(0, math.pi, n)
    r = rng.uniform(0.1, 0.2, n) * rng.choice(signs, n)
    z = rng.uniform(0.0, 0.1, n)
    q = np.zeros((n, 5))
    q[:, 0] = t1
    pts = np.stack([r * np.cos(t1), r * np.sin(t1), z], axis=1)
    return Workspace(
        q=q,
        points=pts,
        manipulability=np.ones(n),
        voxel=0.01,
        cell=0.0025,
        q_span=math.pi,
        theta1_offset=0.0,
        reach_bound=1.0,
        route="test",
    )


def test_revolution_volume_of_a_known_solid() -> None:
    exact = math.pi * 0.1 * (0.2**2 - 0.1**2) / 2  # half a thick ring: pi * int r dr dz
    assert _box((1,)).revolution_volume == pytest.approx(exact, rel=0.03)
    assert _box((1, -1)).revolution_volume == pytest.approx(2 * exact, rel=0.03)  # the other half


def test_volume_of_the_paper_arm(ws) -> None:
    assert ws.planar
    a, b = sample_workspace(samples=200_000, seed=5), sample_workspace(samples=200_000, seed=6)
    # the cross-section estimate is repeatable at this density (it converges to ~0.15 m^3 with
    # more samples); voxels under-fill at this density
    assert a.revolution_volume == pytest.approx(b.revolution_volume, rel=0.02)
    assert 0.13 < a.revolution_volume < 0.17
    assert a.voxel_volume < a.revolution_volume
    assert a.revolution_volume < 2 / 3 * math.pi * a.reach**3  # less than the hemisphere of the reach


def test_plots_are_written(ws, tmp_path) -> None:
    import matplotlib.image

    paths = plot_workspace(ws, tmp_path / "plots", max_points=20_000)
    assert [p.name for p in paths] == ["workspace_side.png", "workspace_top.png"]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        img = matplotlib.image.imread(p)[..., :3]
        coloured = np.mean(np.ptp(img, axis=-1) > 0.2)  # scatter points, not white or grey
        assert coloured > 0.05, p


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="samples"):
        sample_workspace(samples=0)
    with pytest.raises(ValueError, match="voxel"):
        sample_workspace(samples=10, voxel=0.0)
    with pytest.raises(ValueError, match="cell"):
        sample_workspace(samples=10, cell=-1.0)


def test_cli_workspace(tmp_path, capsys) -> None:
    assert main(["paper", "workspace", "--samples", "20000", "--out", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["reach_m"] <= out["reach_bound_m"] + 1e-12
    assert all((tmp_path / name).is_file() for name in ("workspace_side.png", "workspace_top.png"))
    assert json.loads((tmp_path / "paper_workspace.json").read_text())["samples"] == 20000


@pytest.mark.parametrize("key", ["ur5", "so100"])
def test_workspace_of_urdf_arms(key: str, tmp_path) -> None:
    """URDF arms go through Pinocchio: the points and manipulability are the tool frame's."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("urdf_arms", Path(__file__).with_name("test_urdf_arms.py"))
    urdf_arms = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(urdf_arms)
    arm = (
        Arm.from_urdf(urdf_arms.UR5, tip="tool0")
        if key == "ur5"
        else Arm.from_urdf(urdf_arms.SO100, tip="gripper", locked=["gripper"])
    )
    ws = sample_workspace(arm, samples=3000, seed=2)
    assert ws.route == "Pinocchio" and ws.q.shape == (3000, arm.nq)
    assert np.all(arm.within_limits(ws.q))
    idx = np.arange(0, ws.samples, 97)
    np.testing.assert_allclose(ws.points[idx], arm.fk(ws.q[idx])[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(
        ws.manipulability[idx], arm.manipulability(ws.q[idx], kind="translational"), rtol=1e-9, atol=1e-15
    )
    assert 0.5 * arm.reach < ws.reach <= ws.reach_bound == arm.reach
    # SO-100: yaw, then pitches in one vertical plane (the shoulder offset lies in it)
    assert ws.planar == (key == "so100")
    assert (ws.revolution_volume is not None) == (key == "so100")
    assert ws.volume > 0.0
    paths = plot_workspace(ws, tmp_path, max_points=2000, prefix=key)
    assert [p.name for p in paths] == [f"{key}_side.png", f"{key}_top.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)
