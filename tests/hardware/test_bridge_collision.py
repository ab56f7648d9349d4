"""The bridge refuses a colliding motion before anything reaches the (emulated) board."""

from __future__ import annotations

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.collision import CollisionChecker, Scene
from arm5_pin.exceptions import CollisionError
from arm5_pin.hardware.bridge import ServoBridge
from arm5_pin.hardware.emulator import EmulatedBoard
from arm5_pin.trajectory import plan_move

pytestmark = pytest.mark.firmware

UP = np.radians([90, 90, 0, 0, 90])
DOWN = np.radians([90, 0, -30, 0, 90])  # link5 on the table


@pytest.fixture(scope="module")
def bridge():
    board = EmulatedBoard(max_seconds=300)
    board.start()
    br = ServoBridge(board.port, timeout=1.0)
    yield br
    br.close()
    board.close()


def test_colliding_moves_and_streams_are_refused_before_sending(bridge) -> None:
    arm = Arm.default()
    checker = CollisionChecker(arm, Scene.paper())
    bridge.enable()
    bridge.move_to(UP, 0.0, checker=checker)  # free: sent
    before = bridge.status()
    with pytest.raises(CollisionError, match="move_to collides: link5 / table"):
        bridge.move_to(DOWN, 1.0, checker=checker)
    traj = plan_move(UP, DOWN, arm=arm)
    with pytest.raises(CollisionError, match=r"stream collides: link5 / table at t = "):
        bridge.stream(traj, checker=checker)
    t, Q = traj.resample(50.0)
    with pytest.raises(CollisionError, match="stream collides"):
        bridge.stream((t, Q), checker=checker)
    after = bridge.status()
    # only the STATUS frames reached the board (the move_to check reads one itself)
    assert after.rx_frames - before.rx_frames == 2
    assert after.stream_setpoints == before.stream_setpoints
    assert after.pulse_us == before.pulse_us
    free = plan_move(UP, np.radians([60, 90, 0, 0, 90]), arm=arm)
    report = bridge.stream(free, checker=checker)
    assert bridge.status().stream_setpoints - after.stream_setpoints == len(free.resample(50.0)[0])
    assert report is not None
