"""``ok`` of a timed Cartesian motion means the timed joint trajectory is within every limit (issue 15, #4, #8)."""

from __future__ import annotations

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.motion.cartesian import MAX_SAMPLES, MotionInputError, plan_cartesian


def _check_at_2khz(arm: Arm, m, q0: np.ndarray) -> None:
    tt = np.linspace(0.0, m.trajectory.duration, int(m.trajectory.duration * 2000) + 2)
    S = m.trajectory.sample(tt)
    assert np.all(S.q >= arm.lower - 1e-9) and np.all(S.q <= arm.upper + 1e-9)
    assert np.all(np.abs(S.qd) <= arm.velocity_limit * (1 + 1e-6))
    assert np.all(np.abs(S.qdd) <= arm.acceleration_limit * (1 + 1e-6))
    np.testing.assert_allclose(S.q[0], q0, atol=1e-6)


def test_position_mode_ok_means_within_limits(arm: Arm) -> None:
    rng = np.random.default_rng(2)
    n_ok = n_refused = 0
    for k in range(60):
        q0 = arm.random_configuration(1, rng=k)[0]
        q1 = np.clip(q0 + rng.normal(scale=0.3, size=5), arm.lower, arm.upper)
        m = plan_cartesian(
            arm, arm.fk(q0), arm.fk(q1), mode="position", q0=q0, linear_speed_limit=0.2, linear_acceleration_limit=1.0
        )
        if m.success:
            n_ok += 1
            _check_at_2khz(arm, m, q0)
        elif m.path.success:  # the IK is fine, the timing is not: the violations say why
            n_refused += 1
            assert m.violations and "limits broken" in m.summary()
    assert n_ok >= 10 and n_refused >= 1


def test_far_target_is_unreachable_without_a_huge_allocation(arm: Arm) -> None:
    q0 = np.radians([90.0, 60.0, -30.0, -20.0, 90.0])
    T0 = arm.fk(q0)
    T1 = T0.copy()
    T1[0, 3] += 1e6
    m = plan_cartesian(arm, T0, T1, q0=q0)
    assert not m.success and m.path.first_failure is not None
    assert m.path.results[-1].status.value == "unreachable"
    assert len(m.times) <= 1000


def test_too_many_samples_is_refused(arm: Arm) -> None:
    q0 = np.radians([90.0, 60.0, -30.0, -20.0, 90.0])
    T0 = arm.fk(q0)
    T1 = T0.copy()
    T1[2, 3] -= 0.05
    with pytest.raises(MotionInputError, match=f"rate_hz: .*more than {MAX_SAMPLES}"):
        plan_cartesian(arm, T0, T1, q0=q0, linear_speed_limit=1e-6, linear_acceleration_limit=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"linear_speed_limit": "a"}, "linear_speed_limit"),
        ({"linear_speed_limit": 1 + 2j}, "linear_speed_limit"),
        ({"linear_acceleration_limit": float("nan")}, "linear_acceleration_limit"),
        ({"rate_hz": 0.0}, "rate_hz"),
        ({"q0": [1e300] * 5}, "q0"),
        ({"q0": [4.0, 1.0, 0.0, 0.0, 1.0]}, "q0"),
        ({"profile": "linear"}, "profile"),
        ({"kind": "spiral"}, "kind"),
    ],
)
def test_bad_arguments_are_typed_errors(arm: Arm, kwargs: dict, field: str) -> None:
    q0 = np.radians([90.0, 60.0, -30.0, -20.0, 90.0])
    T0 = arm.fk(q0)
    T1 = T0.copy()
    T1[2, 3] -= 0.05
    with pytest.raises(MotionInputError, match=f"^{field}: "):
        plan_cartesian(arm, T0, T1, **kwargs)


def test_rate_message_has_the_right_unit(arm: Arm) -> None:
    T0 = arm.fk(np.radians([90.0, 60.0, -30.0, -20.0, 90.0]))
    with pytest.raises(MotionInputError, match="> 0 Hz"):
        plan_cartesian(arm, T0, T0, rate_hz=-1.0)
