"""The IK on arms with 3, 4, 6 and 7 joints (DH descriptions that are not the paper's).

Targets are made by forward kinematics, so every one is reachable; each answer is checked here
(forward kinematics of the returned q, the joint limits), not by the solver's own flag.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from arm5_pin import Arm
from arm5_pin.ik import IKInputError, IKStatus, cartesian_path, default_seed, jog_step, resolved_rate, solve_ik

#: The tasks FK-made targets of each arm are tested with: all three (a target made by FK is
#: reachable whatever the joint count), position only where the tool's z axis is a joint axis.
CASES = [(3, "position"), (4, "position"), (4, "position+axis")] + [
    (n, m) for n in (6, 7) for m in ("position", "position+axis", "pose")
]


def _within(arm: Arm, q: np.ndarray) -> bool:
    return q.shape == (arm.nq,) and bool(np.all(q >= arm.lower - 1e-12) and np.all(q <= arm.upper + 1e-12))


def _check_answer(arm: Arm, q: np.ndarray, T: np.ndarray, mode: str, tol: float = 1e-6) -> None:
    assert _within(arm, q)
    Tq = arm.fk(q)
    assert np.linalg.norm(Tq[:3, 3] - T[:3, 3]) <= tol
    if mode == "position+axis":
        assert np.linalg.norm(Tq[:3, 2] - T[:3, 2]) <= 2 * tol
    elif mode == "pose":
        assert np.linalg.norm(pin.log3(T[:3, :3] @ Tq[:3, :3].T)) <= tol


def test_default_seed_has_one_value_per_joint(other_arm: Arm) -> None:
    seed = default_seed(other_arm)
    assert _within(other_arm, seed) and not np.allclose(seed[1:-1], 0.0)


@pytest.mark.parametrize(("n", "mode"), CASES)
def test_solve_ik_fk_targets(arms: dict[int, Arm], n: int, mode: str) -> None:
    arm = arms[n]
    Q = arm.random_configuration(40, rng=3)
    q0 = arm.random_configuration(1, rng=4)[0]
    for q in Q:
        T = arm.fk(q)
        for start in (None, q0):
            r = solve_ik(arm, T, mode=mode, q0=start)
            assert r.success, (arm.nq, mode, r.message)
            assert r.status is IKStatus.CONVERGED
            _check_answer(arm, r.q, T, mode)


def test_no_closed_form_and_unreachable(other_arm: Arm) -> None:
    arm = other_arm
    T = arm.fk(default_seed(arm))
    with pytest.raises(IKInputError, match="closed_form"):
        solve_ik(arm, T, mode="position", closed_form=True)
    far = [10.0 * arm.params.reach, 0.0, 0.0]
    r = solve_ik(arm, far, mode="position")
    assert not r.success and r.status is IKStatus.UNREACHABLE and _within(arm, r.q)


def test_resolved_rate_and_jog(other_arm: Arm) -> None:
    arm = other_arm
    q = arm.lower + 0.3 * (arm.upper - arm.lower)  # generic, away from singularities
    v = np.array([0.0, 0.0, 0.01])
    r = resolved_rate(arm, q, v, mode="position")
    assert r.qd.shape == (arm.nq,) and r.scale == 1.0
    np.testing.assert_allclose(arm.jacobian(q)[:3] @ r.qd, v, atol=1e-6)
    if arm.nq >= 6:
        w = np.array([0.0, 0.05, 0.0])
        r = resolved_rate(arm, q, v, w, mode="pose")
        np.testing.assert_allclose(arm.jacobian(q) @ r.qd, np.concatenate((v, w)), atol=1e-6)
    q1, rj = jog_step(arm, q, v, dt=0.02)
    assert _within(arm, q1)
    moved = arm.fk(q1)[:3, 3] - arm.fk(q)[:3, 3]
    np.testing.assert_allclose(moved, v * 0.02, atol=2e-6)


@pytest.mark.parametrize(("n", "mode"), CASES)
def test_cartesian_line(arms: dict[int, Arm], n: int, mode: str) -> None:
    arm = arms[n]
    q0 = default_seed(arm)
    T0 = arm.fk(q0)
    T1 = arm.fk(q0 + 0.15)
    s = np.linspace(0.0, 1.0, 21)
    # a 4-joint arm keeps its approach in the vertical plane through the tool, as the paper's
    orientation = "arm" if n < 6 else "slerp"
    res = cartesian_path(arm, T0, T1, s, mode=mode, q0=q0, orientation=orientation)
    assert res.success, res.summary()
    assert res.q.shape == (21, arm.nq)
    for k, qk in enumerate(res.q):
        _check_answer(arm, qk, res.poses[k], mode)
    assert np.abs(np.diff(res.q, axis=0)).max() < 0.35
