"""read_csv, the counterpart of write_csv: round trip and errors that name the line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from arm5_pin.trajectory import TrajectoryError, plan_move, read_csv

NAMES = [f"joint{i}" for i in range(1, 6)]


def test_round_trip_ignores_extra_columns(tmp_path: Path) -> None:
    traj = plan_move(np.zeros(5), np.radians([10, 20, 30, 40, 50]), "quintic", 1.0)
    path = traj.to_csv(tmp_path / "m.csv", 50.0, derivatives=True)
    t, q = read_csv(path, NAMES)
    t_ref, q_ref = traj.resample(50.0)
    np.testing.assert_array_equal(t, t_ref)
    np.testing.assert_array_equal(q, q_ref)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "expected a header and at least one row"),
        ("t,joint1,joint2,joint3,joint4\n0,0,0,0,0\n", "missing columns joint5"),
        ("t,joint1,joint2,joint3,joint4,joint5\n0,0,0,0,0,0\n0.1,0,x,0,0,0\n", ":3: expected numbers"),
        ("t,joint1,joint2,joint3,joint4,joint5\n0,0,0,0,0,0\n0.1,0,0\n", ":3: expected numbers"),
        ("t,joint1,joint2,joint3,joint4,joint5\n0,0,0,0,0,0\n0.1,0,nan,0,0,0\n", ":3: values must be finite"),
        (
            "t,joint1,joint2,joint3,joint4,joint5\n0,0,0,0,0,0\n0.2,0,0,0,0,0\n0.1,0,0,0,0,0\n",
            ":4: column t must increase",
        ),
    ],
)
def test_bad_files(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(TrajectoryError, match=message) as info:
        read_csv(path, NAMES)
    assert info.value.field == "csv" and isinstance(info.value, ValueError)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(TrajectoryError, match="csv: cannot read"):
        read_csv(tmp_path / "nope.csv", NAMES)
