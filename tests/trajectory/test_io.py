"""Resampling for streaming, CSV/JSON export, plots, bad input, and ``arm5 plan``."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from arm5_pin.cli import main
from arm5_pin.trajectory import (
    CubicProfile,
    QuinticProfile,
    SCurveProfile,
    TimeScaling,
    TrajectoryError,
    TrapezoidProfile,
    from_samples,
    plan_move,
    plan_via,
    resample_times,
)

Q0 = np.radians([10.0, 30.0, 0.0, 20.0, 90.0])
QF = np.radians([120.0, 90.0, -45.0, 60.0, 90.0])


@pytest.mark.parametrize("rate", [50.0, 100.0, 333.0, 1000.0])
def test_resample_includes_the_end_point_exactly(rate):
    for T in (1.0, 1.2345, 0.02, 2.0 / 3.0):
        traj = QuinticProfile(Q0, QF, T)
        t, q = traj.resample(rate)
        assert t[0] == 0.0 and t[-1] == T
        assert q.shape == (t.size, 5)
        dt = np.diff(t)
        assert np.allclose(dt[:-1], 1.0 / rate, rtol=1e-12)
        assert 0.0 < dt[-1] <= 1.0 / rate * (1 + 1e-9)
        assert np.abs(q[-1] - QF).max() < 1e-12 and np.abs(q[0] - Q0).max() < 1e-15
    assert resample_times(1.0, 50.0).size == 51  # 1 s at 50 Hz: 0, 0.02, ..., 1.0


def test_sample_shapes_and_clamping():
    traj = SCurveProfile(Q0, QF, 1.0)
    s = traj.sample(0.5)
    assert s.q.shape == s.qd.shape == s.qdd.shape == s.qddd.shape == (5,)
    s = traj.sample(np.zeros((3, 4)))
    assert s.q.shape == (3, 4, 5)
    out = traj.sample(np.array([-1.0, 2.0]))
    assert np.abs(out.q[0] - Q0).max() < 1e-15 and np.abs(out.q[1] - QF).max() < 1e-12


def test_csv_and_json_export(tmp_path):
    traj = plan_move(Q0, QF, profile="trapezoid", velocity_limit=2.0, acceleration_limit=8.0)
    path = traj.to_csv(tmp_path / "sub" / "move.csv", rate_hz=100.0)
    with path.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t", "joint1", "joint2", "joint3", "joint4", "joint5"]
    data = np.array(rows[1:], dtype=float)
    t, q = traj.resample(100.0)
    assert np.array_equal(data[:, 0], t) and np.array_equal(data[:, 1:], q)  # exact round trip
    d = traj.to_csv(tmp_path / "d.csv", 50.0, joint_names=list("abcde"), derivatives=True)
    header = d.read_text().splitlines()[0].split(",")
    assert header[:3] == ["t", "a", "b"] and header[6] == "a_qd" and header[-1] == "e_qdd"
    js = traj.to_json(tmp_path / "move.json", rate_hz=50.0)
    back = json.loads((tmp_path / "move.json").read_text())
    assert back == js and back["units"] == {"t": "s", "q": "rad"}
    assert back["t"][-1] == traj.duration and len(back["q"]) == len(back["t"])
    with pytest.raises(TrajectoryError, match="^joint_names"):
        traj.to_csv(tmp_path / "x.csv", joint_names=["a"])
    with pytest.raises(TrajectoryError, match="^rate_hz"):
        traj.resample(0.0)


def test_plot_writes_a_png_of_angle_velocity_acceleration(tmp_path):
    from matplotlib.image import imread

    traj = CubicProfile(Q0, QF, 2.0)
    fig = traj.plot(tmp_path / "cubic.png", deg=True, title="cubic")
    axes = fig.get_axes()
    assert len(axes) == 3
    assert [len(ax.get_lines()) for ax in axes] == [5, 5, 5]
    assert axes[2].get_ylabel().startswith("acceleration (deg/s")
    # the plotted acceleration starts at 6 D / T^2 (deg/s^2): the paper's Figure 4
    y = axes[2].get_lines()[0].get_ydata()
    assert y[0] == pytest.approx(math.degrees(6 * (QF[0] - Q0[0]) / 4.0))
    img = imread(tmp_path / "cubic.png")
    assert img.ndim == 3 and img.shape[0] > 400 and img.std() > 0.05
    # a trajectory that is not piecewise polynomial plots too
    rec = from_samples(*traj.resample(100.0))
    rec.plot(tmp_path / "rec.png")
    assert (tmp_path / "rec.png").stat().st_size > 10_000


BAD_INPUTS = [
    (lambda: CubicProfile(Q0, QF, 0.0), "duration"),
    (lambda: CubicProfile(Q0, QF, -1.0), "duration"),
    (lambda: CubicProfile(Q0, QF, float("nan")), "duration"),
    (lambda: QuinticProfile(Q0, QF[:4], 1.0), "qf"),
    (lambda: QuinticProfile([0.0, float("nan")], [1.0, 1.0], 1.0), "q0"),
    (lambda: QuinticProfile(Q0, QF, 1.0, v0=[1.0, 2.0]), "v0"),
    (lambda: TrapezoidProfile(Q0, QF, 1.0, accel_fraction=0.7), "accel_fraction"),
    (lambda: TrapezoidProfile.from_limits(Q0, QF, 0.0, 1.0), "velocity_limit"),
    (lambda: TrapezoidProfile.from_limits(Q0, QF, 1.0, [1.0, 1.0, -1.0, 1.0, 1.0]), "acceleration_limit"),
    (lambda: SCurveProfile.from_limits(Q0, QF, 1.0, 1.0, float("nan")), "jerk_limit"),
    (lambda: SCurveProfile.from_limits(Q0, QF, [1.0] * 4, 1.0, 1.0), "velocity_limit"),
    (lambda: SCurveProfile.from_limits(Q0, Q0, 1.0, 1.0, 1.0), "qf"),
    (lambda: SCurveProfile(Q0, QF, 1.0, jerk_fraction=0.0), "jerk_fraction"),
    (lambda: plan_move(Q0, QF), "duration"),
    (lambda: plan_move(Q0, QF, velocity_limit=1.0), "acceleration_limit"),
    (lambda: plan_move(Q0, QF, profile="sine", duration=1.0), "profile"),
    (lambda: plan_move(Q0, QF, duration=1.0, sync="none"), "sync"),
    (lambda: TimeScaling.from_limits(0.0, 1.0, 1.0), "length"),
    (lambda: TimeScaling.from_limits(1.0, -1.0, 1.0), "velocity_limit"),
    (lambda: plan_via([[0.0, 1.0]], times=[0.0]), "waypoints"),
    (lambda: plan_via([[0.0, 1.0], [1.0, float("inf")]], times=[0.0, 1.0]), "waypoints"),
]


@pytest.mark.parametrize(("make", "field"), BAD_INPUTS)
def test_bad_input_names_the_field(make, field):
    with pytest.raises(ValueError, match=f"^{field}: ") as info:
        make()
    assert isinstance(info.value, TrajectoryError) and info.value.field == field


def test_bad_input_with_an_arm(arm):
    with pytest.raises(TrajectoryError, match=r"^qf: joint 3 = 2 rad is outside the joint limits"):
        plan_move(arm.neutral(), np.array([1.0, 1.0, 2.0, 0.0, 1.0]), arm=arm)
    with pytest.raises(TrajectoryError, match=r"^q0: expected 5 values"):
        plan_move([0.1, 0.2], arm.neutral(), arm=arm)


def test_cli_plan_writes_png_and_csv_and_prints_metrics(tmp_path, capsys):
    out = tmp_path / "plan"
    rc = main(
        [
            *"plan --from 10 30 0 20 90 --to 120 90 -45 60 90 --deg".split(),
            "--profile",
            "cubic",
            "--duration",
            "2",
            "--rate",
            "100",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    captured = capsys.readouterr()
    assert "deg/s^2" in captured.out and "joint1" in captured.out
    assert "[3/3] wrote" in captured.err
    with (out / "trajectory.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t", "joint1", "joint2", "joint3", "joint4", "joint5"]
    assert len(rows) == 1 + 201 and float(rows[-1][0]) == 2.0
    assert np.allclose(np.array(rows[-1][1:], dtype=float), QF, atol=1e-12)
    assert (out / "trajectory.png").stat().st_size > 10_000
    # the jump line of the table: 6 D / T^2 for joint 1, in deg/s^2
    line = next(ln for ln in captured.out.splitlines() if ln.startswith("joint1"))
    assert float(line.split()[-1]) == pytest.approx(6 * 110.0 / 4.0, abs=1e-3)

    rc = main(
        [
            *"plan --from 10 30 0 20 90 --to 120 90 -45 60 90 --deg".split(),
            "--json",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["profile"] == "scurve" and max(d["max_acceleration_jump_rad_s2"]) == 0.0


MOVE = ["--from", "0", "0", "0", "0", "0", "--to", "1", "1", "1", "1", "1"]


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["--from", "0", "0", "0", "0", "0", "--to", "1", "1", "1", "1", "9"], "--to"),
        (["--from", "0", "0", "0", "0", "--to", "1", "1", "1", "1", "1"], "--from"),
        ([*MOVE, "--duration", "0.01"], "--duration"),
        ([*MOVE, "--duration", "-1"], "--duration"),
        ([*MOVE, "--rate", "0"], "--rate"),
        ([*MOVE, "--jerk", "-3"], "--jerk"),
    ],
)
def test_cli_plan_bad_input(tmp_path, capsys, argv, flag):
    rc = main(["plan", *argv, "--out", str(tmp_path / "x")])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"arm5 plan: error: {flag}:")
    assert not (tmp_path / "x").exists()  # nothing written on bad input
