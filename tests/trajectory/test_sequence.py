"""Moves one after the other, pauses, and the import cost of the package."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from arm5_pin.cli import main
from arm5_pin.trajectory import (
    CubicProfile,
    QuinticProfile,
    TrajectoryError,
    concatenate,
    hold,
    plan_move,
)

HOME = np.radians([90.0, 90.0, 0.0, 0.0, 90.0])
PICK = np.radians([40.0, 60.0, -30.0, -20.0, 45.0])


def test_pick_and_place_cycle(arm):
    go = plan_move(HOME, PICK, profile="scurve", arm=arm)
    back = plan_move(PICK, HOME, profile="quintic", arm=arm)
    cycle = concatenate(go, hold(PICK, 0.5), back)
    assert cycle.duration == pytest.approx(go.duration + 0.5 + back.duration, rel=1e-15)
    t, q = cycle.resample(50.0)
    assert t[-1] == cycle.duration and np.abs(q[-1] - HOME).max() < 1e-12
    # the parts, shifted in time
    mid = go.duration + 0.25
    assert np.abs(cycle.sample(mid).q - PICK).max() < 1e-12 and np.abs(cycle.sample(mid).qd).max() == 0.0
    s = np.linspace(0, back.duration, 7)
    assert np.abs(cycle.sample(go.duration + 0.5 + s).q - back.sample(s).q).max() < 1e-12
    m = cycle.metrics()
    assert m.max_acceleration_jump.max() < 1e-9  # S-curve, rest, quintic: C2 throughout
    assert np.allclose(m.peak_velocity, np.maximum(go.metrics().peak_velocity, back.metrics().peak_velocity))


def test_sequence_reports_jumps_at_the_junctions():
    a = CubicProfile(HOME, PICK, 1.0)
    b = CubicProfile(PICK, HOME, 2.0)
    m = concatenate(a, b).metrics()
    at_junction = [j for j in m.acceleration_jumps if j.t == 1.0]
    D = PICK - HOME
    # a ends at -6 D/1^2, b starts at 6 (-D)/2^2: the step is -1.5 D + 6 D
    expected = {j: -6 * D[j] / 4.0 + 6 * D[j] for j in range(5) if D[j] != 0}
    assert {j.joint: pytest.approx(j.size) for j in at_junction} == expected


def test_sequence_refuses_parts_that_do_not_meet():
    with pytest.raises(TrajectoryError, match="^parts: part 1 starts .* rad away"):
        concatenate(CubicProfile(HOME, PICK, 1.0), CubicProfile(HOME, PICK, 1.0))
    with pytest.raises(TrajectoryError, match="^parts: part 1 starts with a velocity"):
        concatenate(QuinticProfile(HOME, PICK, 1.0, vf=0.5), hold(PICK, 1.0))
    with pytest.raises(TrajectoryError, match="^parts: part 1 has 2 joints"):
        concatenate(hold(HOME, 1.0), hold([1.0, 1.0], 1.0))
    with pytest.raises(TrajectoryError, match="^duration"):
        hold(HOME, 0.0)


def test_cli_speed_fraction_slows_the_move(capsys, tmp_path):
    argv = [
        *"plan --from 10 30 0 20 90 --to 120 90 -45 60 90 --deg".split(),
        "--json",
        "--out",
        str(tmp_path),
    ]
    assert main(argv) == 0
    fast = capsys.readouterr().out
    assert main([*argv, "--speed", "0.5"]) == 0
    slow = capsys.readouterr().out
    assert json.loads(slow)["duration_s"] == pytest.approx(2 * json.loads(fast)["duration_s"], rel=1e-12)
    assert main([*argv, "--speed", "1.5"]) == 2
    assert capsys.readouterr().err.startswith("arm5 plan: error: --speed:")


def test_importing_the_planner_does_not_import_matplotlib():
    code = "import sys, arm5_pin.trajectory; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
