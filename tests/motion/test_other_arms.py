"""Timed Cartesian lines on arms with 3, 4, 6 and 7 joints (DH descriptions that are not the paper's)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from arm5_pin import Arm
from arm5_pin.ik import default_seed
from arm5_pin.motion.cartesian import plan_cartesian

CASES = [(n, "position") for n in (3, 4, 6, 7)] + [(4, "position+axis"), (6, "pose"), (7, "pose")]


@pytest.mark.parametrize(("n", "mode"), CASES)
def test_plan_cartesian_line(arms: dict[int, Arm], n: int, mode: str) -> None:
    arm = arms[n]
    q0 = default_seed(arm)
    T0 = arm.fk(q0)
    T1 = arm.fk(q0 + 0.1)
    m = plan_cartesian(arm, T0, T1, mode=mode, q0=q0, linear_speed_limit=0.05, orientation="arm" if n < 6 else "slerp")
    assert m.success, m.summary()
    t, Q = m.trajectory.resample(100.0)
    assert Q.shape[1] == arm.nq
    assert np.all(Q >= arm.lower - 1e-9) and np.all(Q <= arm.upper + 1e-9)
    # every IK sample is on the straight line, the ends are the two poses
    p0, p1 = T0[:3, 3], T1[:3, 3]
    d = (p1 - p0) / np.linalg.norm(p1 - p0)
    for qk in m.path.q:
        p = arm.fk(qk)[:3, 3]
        off = (p - p0) - ((p - p0) @ d) * d
        assert np.linalg.norm(off) < 1e-6
    Tend = arm.fk(Q[-1])
    assert np.linalg.norm(Tend[:3, 3] - p1) < 1e-6
    if mode == "pose":
        assert np.linalg.norm(pin.log3(T1[:3, :3] @ Tend[:3, :3].T)) < 1e-6
    np.testing.assert_allclose(Q[0], m.path.q[0], atol=1e-12)
