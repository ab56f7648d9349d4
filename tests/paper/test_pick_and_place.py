"""The pick and place of the paper's four cases: reaches every target, stays within limits."""

from __future__ import annotations

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.paper import recovered_cases
from arm5_pin.paper.pick_and_place import HOME_DEG, PickAndPlaceError, plan_pick_and_place


@pytest.fixture(scope="module")
def plan(arm: Arm):
    return plan_pick_and_place(arm)


def test_plan_is_within_every_limit(plan, arm: Arm) -> None:
    assert plan.success and plan.within_limits and plan.within_speeds
    assert plan.cases == [1, 2, 3, 4]
    assert np.all(plan.metrics.peak_velocity <= arm.velocity_limit)
    assert np.all(plan.metrics.peak_acceleration <= arm.acceleration_limit)
    # starts and ends at home, at rest
    s = plan.trajectory.sample(np.array([0.0, plan.duration]))
    np.testing.assert_allclose(s.q, np.radians([HOME_DEG, HOME_DEG]), atol=1e-12)
    np.testing.assert_allclose(s.qd, 0.0, atol=1e-12)


def test_the_tool_reaches_every_object_and_the_station(plan, arm: Arm) -> None:
    cases = recovered_cases()
    np.testing.assert_allclose(plan.picks, arm.fk(cases), atol=1e-15)
    ins = [s for s in plan.segments if s.label.endswith("in to the object")]
    downs = [s for s in plan.segments if s.label.endswith("down to the station")]
    assert len(ins) == len(downs) == 4
    for seg, T_pick in zip(ins, plan.picks, strict=True):
        q = plan.trajectory.sample(np.array([seg.start + seg.duration])).q[0]
        T = arm.fk(q)
        assert np.linalg.norm(T[:3, 3] - T_pick[:3, 3]) < 1e-6
        assert np.degrees(np.arccos(np.clip(T[:3, 2] @ T_pick[:3, 2], -1, 1))) < 1e-4
    for seg in downs:
        q = plan.trajectory.sample(np.array([seg.start + seg.duration])).q[0]
        assert np.linalg.norm(arm.fk(q)[:3, 3] - plan.station[:3, 3]) < 1e-6


def test_straight_lines_are_straight(plan, arm: Arm) -> None:
    seg = next(s for s in plan.segments if s.kind == "line")
    t = np.linspace(seg.start, seg.start + seg.duration, 41)
    p = arm.fk(plan.trajectory.sample(t).q)[:, :3, 3]
    d = (p[-1] - p[0]) / np.linalg.norm(p[-1] - p[0])
    off_line = np.linalg.norm(np.cross(p - p[0], d), axis=1)
    assert off_line.max() < 1e-4  # m; C1 interpolation between 100 Hz IK samples


def test_segments_tile_the_motion(plan) -> None:
    ends = [s.start + s.duration for s in plan.segments]
    starts = [s.start for s in plan.segments[1:]]
    np.testing.assert_allclose(starts, ends[:-1])
    assert ends[-1] == pytest.approx(plan.duration)
    assert {s.kind for s in plan.segments} == {"joint", "line", "dwell"}


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"cases": [5]}, r"cases: expected case numbers among 1, 2, 3, 4, got \[5\]"),
        ({"cases": []}, "cases: expected"),
        ({"clearance": 0.0}, "clearance: must be > 0 m"),
        ({"speed_fraction": 1.5}, r"speed_fraction: must be in \(0, 1\]"),
        ({"home": [0, 0, np.nan, 0, 0]}, "home: entry 2 is nan"),
    ],
)
def test_bad_input(arm: Arm, kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        plan_pick_and_place(arm, **kwargs)


def test_an_unreachable_station_is_reported(arm: Arm) -> None:
    with pytest.raises(PickAndPlaceError, match="above the discharge station: .*beyond the arm's reach"):
        plan_pick_and_place(arm, cases=[1], station=(0.6, 0.0, 0.0))
    with pytest.raises(PickAndPlaceError, match="case 1: down to the station: .*joint_limits"):
        plan_pick_and_place(arm, cases=[1], station=(-0.08, 0.10, 0.02))
