"""Every servo driver keeps the :class:`~arm5_pin.hardware.driver.ServoDriver` interface: each member
is there and behaves as documented on the driver's real firmware (an emulated board or bus).

A driver joins these tests by one entry in ``DRIVERS``: a factory that returns an unopened driver
for an arm, and (optionally) the hardware's own count of the commands it received, which shows
that a refused command sent nothing.

Waits are on the hardware's clock or state, never the host's.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.exceptions import InputError
from arm5_pin.hardware import ServoBridge
from arm5_pin.hardware.driver import (
    DRIVER_MEMBERS,
    DriverCapabilities,
    DriverError,
    DriverLimits,
    DriverState,
    JointState,
    ServoDriver,
    ServoRangeError,
    StreamReport,
)


@dataclass
class DriverUnderTest:
    """A driver to run through the conformance tests.

    Attributes:
        driver: The driver, not opened yet.
        received: The number of commands the hardware has received, by its own counter (one
            read may count itself); ``None`` when the hardware has no such counter.
    """

    driver: ServoDriver
    received: Callable[[], int] | None = None


def mega2560_sim(arm: Arm) -> DriverUnderTest:
    """The Mega2560 firmware on the emulated board (``ServoBridge("sim")``)."""
    bridge = ServoBridge("sim", arm, timeout=5.0, connect=False)  # a reply from a board slowed by a busy machine
    return DriverUnderTest(bridge, received=lambda: bridge.status().rx_frames)


def feetech_sim(arm: Arm) -> DriverUnderTest:
    """The arm on STS3215 bus servos on the emulated Feetech bus (``FeetechDriver("sim")``)."""
    from arm5_pin.description.bus import with_bus_servos
    from arm5_pin.hardware.feetech.driver import FeetechDriver
    from arm5_pin.hardware.feetech_sim import Instruction

    driver = FeetechDriver("sim", with_bus_servos(arm.params), timeout=2.0, open=False)
    return DriverUnderTest(driver, received=lambda: sum(driver.sim.stats[i.name] for i in Instruction))


#: Every driver the conformance tests run: ``pytest.param(factory, id=..., marks=...)``.
DRIVERS = [
    pytest.param(mega2560_sim, id="mega2560-sim", marks=pytest.mark.firmware),
    pytest.param(feetech_sim, id="feetech-sim"),
]


@pytest.fixture(params=DRIVERS)
def driver_factory(request: pytest.FixtureRequest) -> Callable[[Arm], DriverUnderTest]:
    """Each driver of ``DRIVERS`` in turn."""
    return request.param


@pytest.fixture
def under_test(driver_factory, arm: Arm) -> Iterator[DriverUnderTest]:
    """The driver of ``driver_factory`` for the paper's arm, opened; closed at the end."""
    dut = driver_factory(arm)
    dut.driver.open()
    try:
        yield dut
    finally:
        dut.driver.close()


def _mid(limits: DriverLimits) -> np.ndarray:
    return 0.5 * (limits.lower + limits.upper)


def _inside(limits: DriverLimits, fraction: np.ndarray) -> np.ndarray:
    """Angles at ``fraction`` (0..1) of each joint's range, 5 % clear of the limits."""
    f = 0.05 + 0.9 * np.asarray(fraction, dtype=float)
    return limits.lower + f * (limits.upper - limits.lower)


def _tolerance(limits: DriverLimits) -> np.ndarray:
    """How close a commanded angle must read back (rad): the resolution, or 1 mrad if unknown."""
    return limits.resolution if limits.resolution is not None else np.full(limits.n_joints, 1e-3)


def _assert_close(q: np.ndarray | None, want: np.ndarray, limits: DriverLimits) -> None:
    assert q is not None
    err = np.abs(np.asarray(q) - want)
    tol = _tolerance(limits) + 1e-12
    assert (err <= tol).all(), f"read back {q}, commanded {want}: errors {err} above {tol}"


def test_the_driver_has_every_member_of_the_interface_and_describes_itself(driver_factory, arm) -> None:
    driver = driver_factory(arm).driver
    assert isinstance(driver, ServoDriver)
    for name in DRIVER_MEMBERS:
        assert hasattr(type(driver), name), name
    caps = driver.capabilities
    assert isinstance(caps, DriverCapabilities)
    assert caps.max_rate_hz > 0
    limits = driver.limits
    assert isinstance(limits, DriverLimits)
    n = arm.nq
    assert limits.names == tuple(arm.joint_names) and limits.n_joints == n
    for a in (limits.lower, limits.upper, limits.velocity):
        assert np.shape(a) == (n,) and np.isfinite(a).all()
    assert (limits.lower < limits.upper).all() and (limits.velocity > 0).all()
    assert limits.lower == pytest.approx(arm.lower) and limits.upper == pytest.approx(arm.upper)
    if limits.resolution is not None:
        assert np.shape(limits.resolution) == (n,) and (limits.resolution > 0).all()
        assert (limits.resolution < 0.01).all()  # finer than 0.6 deg


def test_open_is_idempotent_and_fresh_hardware_is_disabled(under_test) -> None:
    d = under_test.driver
    d.open()  # already open: nothing changes
    st = d.joint_state()
    assert isinstance(st, JointState)
    assert st.state == DriverState.DISABLED and not st.enabled and not st.moving
    assert st.q_command is None
    caps = d.capabilities
    for name, feedback in [
        ("q_measured", caps.position_feedback),
        ("load", caps.load_feedback),
        ("temperature", caps.temperature_feedback),
        ("voltage", caps.voltage_feedback),
        ("current", caps.current_feedback),
    ]:
        assert (getattr(st, name) is not None) == feedback, name
    assert st.faults == ()


def test_states_run_disabled_holding_moving_holding_estop_and_enable_re_arms(under_test) -> None:
    d = under_test.driver
    limits = d.limits
    qa = _inside(limits, np.full(limits.n_joints, 0.4))
    qb = _inside(limits, np.full(limits.n_joints, 0.6))
    assert d.joint_state().state == DriverState.DISABLED
    d.enable()
    assert d.joint_state().state == DriverState.HOLDING
    d.move_to(qa, 0.2)
    st = d.wait_settled()
    assert isinstance(st, JointState) and st.state == DriverState.HOLDING and st.enabled
    _assert_close(st.q_command, qa, limits)
    d.move_to(qb, 1.0)
    st = d.joint_state()
    assert st.state == DriverState.MOVING and st.moving and st.enabled
    st = d.wait_settled()
    assert st.state == DriverState.HOLDING and not st.moving
    _assert_close(st.q_command, qb, limits)
    d.estop()
    st = d.joint_state()
    assert st.state == DriverState.ESTOP and not st.enabled
    d.enable()
    assert d.joint_state().state == DriverState.HOLDING
    d.disable()
    assert d.joint_state().state == DriverState.DISABLED


def test_angles_round_trip_within_the_resolution(under_test) -> None:
    d = under_test.driver
    limits = d.limits
    rng = np.random.default_rng(7)
    d.enable()
    for fraction in [np.zeros(limits.n_joints), np.ones(limits.n_joints), *rng.random((4, limits.n_joints))]:
        q = _inside(limits, fraction)
        d.move_to(q, 0.0)
        st = d.wait_settled()
        _assert_close(st.q_command, q, limits)
        _assert_close(st.q, q, limits)
    # the limits themselves
    for q in (limits.lower, limits.upper):
        d.move_to(q, 0.0)
        _assert_close(d.wait_settled().q_command, q, limits)
    if d.capabilities.remembers_pose:
        _assert_close(d.last_pose(), limits.upper, limits)


def test_out_of_range_angles_raise_a_typed_error_naming_the_joint_and_send_nothing(under_test) -> None:
    d = under_test.driver
    limits = d.limits
    q0 = _mid(limits)
    d.enable()
    d.move_to(q0, 0.0)
    d.wait_settled()
    before = d.joint_state()
    count0 = under_test.received() if under_test.received else None
    for j, name in enumerate(limits.names):
        for bad in (limits.upper[j] + 0.05, limits.lower[j] - 0.05, float("nan")):
            q = q0.copy()
            q[j] = bad
            calls = [
                lambda q=q: d.move_to(q, 0.5),
                lambda q=q: d.send_setpoint(q, 0.02),
                lambda q=q: d.stream((np.array([0.0, 0.02]), np.stack([q0, q])), 50.0, check_speed=False),
            ]
            for call in calls:
                with pytest.raises(ServoRangeError) as exc:
                    call()
                assert exc.value.joint == name and name in str(exc.value)
    with pytest.raises(InputError):
        d.move_to(q0[:-1], 0.5)
    with pytest.raises(InputError):
        d.send_setpoint(q0[:-1], 0.02)
    if under_test.received is not None:
        # one read of the counter before, one now: nothing else reached the hardware
        assert under_test.received() - count0 <= 1
    st = d.wait_time(0.1)
    assert st.state == before.state == DriverState.HOLDING
    _assert_close(st.q_command, before.q_command, limits)


def test_send_setpoint_streams_live_setpoints_with_a_growing_index(under_test) -> None:
    d = under_test.driver
    limits = d.limits
    q0 = _inside(limits, np.full(limits.n_joints, 0.5))
    d.enable()
    d.move_to(q0, 0.0)
    d.wait_settled()
    dt = 0.02
    step = 0.2 * limits.velocity * dt  # a fifth of each joint's speed limit
    t0 = d.clock()
    q = q0.copy()
    for k in range(1, 26):
        while d.clock() < t0 + k * dt:  # paced by the hardware's clock
            time.sleep(0.001)
        q = q0 + k * step
        d.send_setpoint(q, dt)
    assert d.joint_state().state in (DriverState.STREAMING, DriverState.MOVING)
    d.stop(halt=False)
    st = d.wait_settled()
    assert st.state == DriverState.HOLDING
    _assert_close(st.q_command, q, limits)
    with pytest.raises(InputError) as exc:
        d.send_setpoint(q, 0.0)
    assert exc.value.field == "dt"


def test_a_stream_ends_holding_its_last_setpoint(under_test) -> None:
    d = under_test.driver
    limits = d.limits
    q0 = _inside(limits, np.full(limits.n_joints, 0.3))
    q1 = _inside(limits, np.full(limits.n_joints, 0.35))
    d.enable()
    d.move_to(q0, 0.0)
    d.wait_settled()
    times = np.arange(21) * 0.02
    Q = q0 + (q1 - q0) * (times / times[-1])[:, None]
    report = d.stream((times, Q), 50.0)
    assert isinstance(report, StreamReport) and report.setpoints == 21
    st = d.wait_settled()
    assert st.state == DriverState.HOLDING
    _assert_close(st.q_command, q1, limits)


def test_stop_halts_a_move_where_it_is(under_test) -> None:
    d = under_test.driver
    limits = d.limits
    qa = _inside(limits, np.full(limits.n_joints, 0.2))
    qb = _inside(limits, np.full(limits.n_joints, 0.8))
    d.enable()
    d.move_to(qa, 0.0)
    d.wait_settled()
    d.move_to(qb, 4.0)
    d.wait_time(0.5)
    d.stop(halt=True)
    st = d.wait_settled()
    assert st.state == DriverState.HOLDING
    q = st.q_command
    assert q is not None and (np.abs(q - qa) > _tolerance(limits)).any() and (np.abs(q - qb) > 0.05).all()
    again = d.wait_time(0.3)
    _assert_close(again.q_command, q, limits)  # held there


def test_the_clock_and_the_state_time_are_the_hardware_s(under_test) -> None:
    d = under_test.driver
    t0 = d.clock()
    st0 = d.joint_state()
    st = d.wait_time(0.3)
    t1 = d.clock()
    assert isinstance(st, JointState)
    assert t1 - t0 >= 0.3 - 1e-3
    assert st.time - st0.time >= 0.3 - 1e-3
    # the state's time is read between the two clock readings, by the same clock
    assert t0 - 0.01 <= st0.time <= t1 + 0.01


def test_per_joint_enable_moves_only_the_enabled_joints(under_test) -> None:
    d = under_test.driver
    if not d.capabilities.per_joint_enable:
        pytest.skip("this hardware enables every joint at once (capabilities.per_joint_enable)")
    limits = d.limits
    qa = _inside(limits, np.full(limits.n_joints, 0.3))
    qb = _inside(limits, np.full(limits.n_joints, 0.7))
    d.enable()
    d.move_to(qa, 0.0)
    d.wait_settled()
    d.enable([0])
    d.move_to(qb, 0.3)
    st = d.wait_settled()
    assert st.q_command is not None
    assert abs(st.q_command[0] - qb[0]) <= _tolerance(limits)[0] + 1e-12
    assert not np.any(np.abs(st.q_command[1:] - qb[1:]) <= 0.05)  # the others stayed (or are off)
    d.enable()  # every joint again: they start from where they stayed
    st = d.wait_time(0.1)
    _assert_close(st.q_command, np.concatenate([qb[:1], qa[1:]]), limits)
    d.move_to(qb, 0.3)
    _assert_close(d.wait_settled().q_command, qb, limits)


def test_estop_now_from_another_thread_stops_the_arm(under_test) -> None:
    d = under_test.driver
    limits = d.limits
    d.enable()
    d.move_to(_inside(limits, np.full(limits.n_joints, 0.2)), 0.0)
    d.wait_settled()
    d.move_to(_inside(limits, np.full(limits.n_joints, 0.8)), 4.0)
    t = threading.Thread(target=d.estop_now)
    t.start()
    t.join(10.0)
    assert not t.is_alive()
    d.estop()  # confirms
    st = d.joint_state()
    assert st.state == DriverState.ESTOP and not st.moving
    with pytest.raises(DriverError):  # refused: enable() re-arms first
        d.move_to(_mid(limits), 0.5)
    d.enable()
    assert d.joint_state().state == DriverState.HOLDING
