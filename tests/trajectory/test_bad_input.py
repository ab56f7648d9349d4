"""Bad input to every public function of the trajectory package: always a TrajectoryError naming the field.

Each entry calls one function with one argument replaced by a bad value; whatever the value (NaN,
infinities, strings, complex numbers, booleans, None, wrong shapes, huge numbers), the call must
raise :class:`TrajectoryError` whose ``field`` is that argument's name -- never a plain numpy
``ValueError``, a ``TypeError``, an ``OverflowError`` or a silent NaN.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.trajectory import (
    CubicProfile,
    CubicSpline,
    MovePlanner,
    PiecewisePolynomial,
    QuinticProfile,
    QuinticSpline,
    SCurveProfile,
    TimeScaling,
    TrajectoryError,
    TrapezoidProfile,
    compute_metrics,
    concatenate,
    from_samples,
    hold,
    minimum_duration,
    motion_limits,
    plan_move,
    plan_via,
    plot_trajectory,
    read_csv,
    resample_times,
    to_json,
    write_csv,
)

ARM = Arm.default()
Q0 = np.radians([10.0, 30.0, 0.0, 20.0, 90.0])
QF = np.radians([120.0, 90.0, -45.0, 60.0, 90.0])
W = np.array([Q0, 0.5 * (Q0 + QF) + 0.05, QF])
TRAJ = plan_move(Q0, QF, arm=ARM)
CUBIC = CubicProfile(Q0, QF, 1.0)
SEQ = concatenate(TRAJ, hold(QF, 0.5))
TS = TimeScaling.scurve(1.0)

_NOT_A_NUMBER = [math.nan, math.inf, -math.inf, "a", "1.0", 1j, 1.0 + 0j, True, None, object(), [1.0, 2.0]]
#: bad values of a positive number (a limit, a rate)
POSITIVE = [*_NOT_A_NUMBER, 0.0, -1.0, -0.0]
#: bad durations (s)
DURATION = [*POSITIVE, 1e300, 10**400]
#: bad sample rates (Hz): 1e300 Hz would need 1e300 samples
RATE = [*POSITIVE, 1e300]
#: bad real numbers where any finite value is fine (start velocities)
REAL = [v for v in _NOT_A_NUMBER if v is not None]
#: bad configurations of 5 joints (rad)
VECTOR = [
    [0.1, 0.2, math.nan, 0.4, 0.5],
    [0.1, 0.2, math.inf, 0.4, 0.5],
    ["a", "b", "c", "d", "e"],
    ["0.1"] * 5,
    [1j] * 5,
    [True] * 5,
    [0.1] * 4,
    [[0.1] * 5],
    [[0.1, 0.2], [0.3]],
    [0.1, 0.2, 1e300, 0.4, 0.5],
    None,
    "abc",
    object(),
]
#: bad configurations where any joint count is fine (the first vector sets it)
ANY_N = [v for v in VECTOR if v != [0.1] * 4]
#: bad optional per-joint vectors (None is allowed: it means zero)
OPTIONAL_VECTOR = [v for v in VECTOR if v is not None and not (isinstance(v, list) and 1e300 in v)]
#: bad per-joint limits (a scalar or 5 values > 0)
LIMIT = [*POSITIVE, [1.0, 1.0, -1.0, 1.0, 1.0], [1.0] * 4, [math.nan] * 5, ["1"] * 5, [1j] * 5]
#: bad counts (integers >= 1)
COUNT = [0, -1, 1.5, math.nan, "3", None, True, 3 + 0j, 10.0]
#: bad choices among strings
CHOICE = ["sine", "", 1, None, ["scurve"], b"scurve", True]
#: bad waypoint arrays (K, 5)
WAYPOINTS = [
    [[0.1] * 5],
    np.full((3, 5), math.nan),
    [["a"] * 5] * 3,
    np.full((3, 5), 1j),
    [[0.1] * 5, [0.2] * 5, [0.3] * 4],
    np.zeros(5),
    np.zeros((3, 0)),
    np.full((3, 5), 1e300),
    None,
    "abc",
]
#: bad times for 3 knots (s)
TIMES = [
    [0.0, 1.0],
    [0.0, 1.0, 1.0],
    [0.0, 2.0, 1.0],
    [0.0, math.nan, 2.0],
    ["0", "1", "2"],
    [0, 1j, 2],
    [0.0, 1e-300, 1.0],
    [0.0, 1.0, 1e300],
    "abc",
    5.0,
]
#: bad sample times (s)
T_SAMPLE = [math.nan, math.inf, -math.inf, "0.5", 1j, None, object(), [0.1, math.nan], ["0.1"], [0.1, 1j]]
PATH = [None, 12, b"x.csv", "", 1.5, object()]
NAMES = ["abcde", ["a"] * 4, [1, 2, 3, 4, 5], ["a", "b", "c", "d", ""], 5, [None] * 5]
FLAG = ["yes", 1, 0, None, 1.0, "False"]
NONNEGATIVE = [*_NOT_A_NUMBER, -1.0, -1e-12]
TRAJECTORY_ARG = [None, 1.0, "traj", Q0, object()]


def _csv(tmp_path_factory):
    return TRAJ.to_csv(tmp_path_factory.mktemp("csv") / "t.csv")


# (name, field, call, bad values)
CASES = [
    ("CubicProfile", "duration", lambda x: CubicProfile(Q0, QF, x), DURATION),
    ("CubicProfile", "q0", lambda x: CubicProfile(x, QF, 1.0), ANY_N),
    ("CubicProfile", "qf", lambda x: CubicProfile(Q0, x, 1.0), VECTOR),
    ("CubicProfile", "v0", lambda x: CubicProfile(Q0, QF, 1.0, v0=x), OPTIONAL_VECTOR + REAL),
    ("CubicProfile", "vf", lambda x: CubicProfile(Q0, QF, 1.0, vf=x), OPTIONAL_VECTOR),
    ("QuinticProfile", "duration", lambda x: QuinticProfile(Q0, QF, x), DURATION),
    ("QuinticProfile", "a0", lambda x: QuinticProfile(Q0, QF, 1.0, a0=x), OPTIONAL_VECTOR + REAL),
    ("QuinticProfile", "af", lambda x: QuinticProfile(Q0, QF, 1.0, af=x), OPTIONAL_VECTOR),
    ("TrapezoidProfile", "duration", lambda x: TrapezoidProfile(Q0, QF, x), DURATION),
    ("TrapezoidProfile", "accel_fraction", lambda x: TrapezoidProfile(Q0, QF, 1.0, x), [*POSITIVE, 0.7]),
    ("TrapezoidProfile", "qf", lambda x: TrapezoidProfile(Q0, x, 1.0), VECTOR),
    ("SCurveProfile", "duration", lambda x: SCurveProfile(Q0, QF, x), DURATION),
    ("SCurveProfile", "accel_fraction", lambda x: SCurveProfile(Q0, QF, 1.0, accel_fraction=x), [*POSITIVE, 0.6]),
    ("SCurveProfile", "jerk_fraction", lambda x: SCurveProfile(Q0, QF, 1.0, jerk_fraction=x), [*POSITIVE, 0.6]),
    ("TrapezoidProfile.from_limits", "q0", lambda x: TrapezoidProfile.from_limits(x, QF, 1.0, 1.0), ANY_N),
    ("TrapezoidProfile.from_limits", "qf", lambda x: TrapezoidProfile.from_limits(Q0, x, 1.0, 1.0), VECTOR),
    ("TrapezoidProfile.from_limits", "velocity_limit", lambda x: TrapezoidProfile.from_limits(Q0, QF, x, 1.0), LIMIT),
    (
        "TrapezoidProfile.from_limits",
        "acceleration_limit",
        lambda x: TrapezoidProfile.from_limits(Q0, QF, 1.0, x),
        LIMIT,
    ),
    (
        "TrapezoidProfile.from_limits",
        "duration",
        lambda x: TrapezoidProfile.from_limits(Q0, QF, 1.0, 1.0, x),
        [v for v in DURATION if v is not None] + [0.01],
    ),
    ("SCurveProfile.from_limits", "q0", lambda x: SCurveProfile.from_limits(x, QF, 1.0, 1.0, 1.0), ANY_N),
    ("SCurveProfile.from_limits", "jerk_limit", lambda x: SCurveProfile.from_limits(Q0, QF, 1.0, 1.0, x), LIMIT),
    (
        "SCurveProfile.from_limits",
        "duration",
        lambda x: SCurveProfile.from_limits(Q0, QF, 1.0, 1.0, 1.0, x),
        [v for v in DURATION if v is not None],
    ),
    ("plan_move", "q0", lambda x: plan_move(x, QF, arm=ARM), VECTOR),
    ("plan_move", "qf", lambda x: plan_move(Q0, x, arm=ARM), VECTOR),
    ("plan_move", "qf", lambda x: plan_move(Q0, x, velocity_limit=1.0, acceleration_limit=1.0), VECTOR),
    ("plan_move", "duration", lambda x: plan_move(Q0, QF, profile="cubic", duration=x), DURATION),
    ("plan_move", "duration", lambda x: plan_move(Q0, QF, profile="quintic", duration=x), DURATION),
    (
        "plan_move",
        "duration",
        lambda x: plan_move(Q0, QF, profile="trapezoid", arm=ARM, duration=x),
        [v for v in DURATION if v is not None],
    ),
    ("plan_move", "profile", lambda x: plan_move(Q0, QF, profile=x, duration=1.0), CHOICE),
    ("plan_move", "sync", lambda x: plan_move(Q0, QF, sync=x, arm=ARM), CHOICE),
    ("plan_move", "velocity_limit", lambda x: plan_move(Q0, QF, velocity_limit=x, acceleration_limit=1.0), LIMIT),
    (
        "plan_move",
        "acceleration_limit",
        lambda x: plan_move(Q0, QF, arm=ARM, acceleration_limit=x),
        [v for v in LIMIT if v is not None],
    ),
    (
        "plan_move",
        "jerk_limit",
        lambda x: plan_move(Q0, QF, arm=ARM, jerk_limit=x),
        [v for v in LIMIT if v is not None],
    ),
    ("minimum_duration", "q0", lambda x: minimum_duration(x, QF, arm=ARM), VECTOR),
    ("motion_limits", "n", lambda x: motion_limits(x, ARM), COUNT),
    ("motion_limits", "velocity_limit", lambda x: motion_limits(5, velocity_limit=x, acceleration_limit=1.0), LIMIT),
    ("MovePlanner", "n_joints", lambda x: MovePlanner(velocity_limit=1.0, acceleration_limit=1.0, n_joints=x), COUNT),
    ("MovePlanner", "profile", lambda x: MovePlanner(ARM, profile=x), CHOICE),
    ("MovePlanner", "sync", lambda x: MovePlanner(ARM, sync=x), CHOICE),
    (
        "MovePlanner",
        "velocity_limit",
        lambda x: MovePlanner(velocity_limit=x, acceleration_limit=1.0, n_joints=5),
        LIMIT,
    ),
    ("MovePlanner.plan", "q0", lambda x: MovePlanner(ARM).plan(x, QF), VECTOR),
    ("MovePlanner.plan", "qf", lambda x: MovePlanner(ARM, profile="trapezoid").plan(Q0, x), VECTOR),
    (
        "MovePlanner.plan",
        "duration",
        lambda x: MovePlanner(ARM).plan(Q0, QF, x),
        [v for v in DURATION if v is not None] + [0.01],
    ),
    ("MovePlanner.plan", "q0", lambda x: MovePlanner(ARM, profile="quintic").plan(x, QF), VECTOR),
    ("plan_via", "waypoints", lambda x: plan_via(x, arm=ARM), WAYPOINTS),
    ("plan_via", "waypoints", lambda x: plan_via(x, times=[0.0, 1.0, 2.0]), WAYPOINTS),
    ("plan_via", "times", lambda x: plan_via(W, times=x), TIMES),
    ("plan_via", "kind", lambda x: plan_via(W, kind=x, arm=ARM), CHOICE),
    ("plan_via", "velocity_limit", lambda x: plan_via(W, velocity_limit=x, acceleration_limit=1.0), LIMIT),
    ("CubicSpline", "times", lambda x: CubicSpline(x, W), TIMES),
    ("CubicSpline", "waypoints", lambda x: CubicSpline([0.0, 1.0, 2.0], x), WAYPOINTS),
    ("CubicSpline", "v0", lambda x: CubicSpline([0.0, 1.0, 2.0], W, v0=x), OPTIONAL_VECTOR + REAL),
    ("QuinticSpline", "af", lambda x: QuinticSpline([0.0, 1.0, 2.0], W, af=x), OPTIONAL_VECTOR + REAL),
    ("from_samples", "times", lambda x: from_samples(x, W), TIMES),
    ("from_samples", "q", lambda x: from_samples([0.0, 1.0, 2.0], x), WAYPOINTS),
    (
        "from_samples",
        "qd",
        lambda x: from_samples([0.0, 1.0, 2.0], W, x),
        [v for v in WAYPOINTS if v is not None] + [np.zeros((2, 5))],
    ),
    ("concatenate", "parts", lambda x: concatenate(TRAJ, x), TRAJECTORY_ARG),
    ("concatenate", "tol", lambda x: concatenate(TRAJ, hold(QF, 1.0), tol=x), NONNEGATIVE),
    ("hold", "q", lambda x: hold(x, 1.0), ANY_N),
    ("hold", "duration", lambda x: hold(Q0, x), DURATION),
    (
        "TimeScaling.from_limits",
        "length",
        lambda x: TimeScaling.from_limits(x, 1.0, 1.0),
        [*REAL[:-1], 0.0, [0.0, 0.0], 1e300, [1j]],
    ),
    ("TimeScaling.from_limits", "velocity_limit", lambda x: TimeScaling.from_limits(0.2, x, 1.0), LIMIT[:-5]),
    ("TimeScaling.from_limits", "acceleration_limit", lambda x: TimeScaling.from_limits(0.2, 1.0, x), LIMIT[:-5]),
    (
        "TimeScaling.from_limits",
        "jerk_limit",
        lambda x: TimeScaling.from_limits(0.2, 1.0, 1.0, x),
        [v for v in LIMIT[:-5] if v is not None],
    ),
    ("TimeScaling.from_limits", "profile", lambda x: TimeScaling.from_limits(0.2, 1.0, 1.0, profile=x), CHOICE),
    (
        "TimeScaling.from_limits",
        "duration",
        lambda x: TimeScaling.from_limits(0.2, 1.0, 1.0, duration=x),
        [v for v in DURATION if v is not None] + [0.01],
    ),
    ("TimeScaling.from_duration", "profile", lambda x: TimeScaling.from_duration(x, 1.0), CHOICE),
    ("TimeScaling.from_duration", "duration", lambda x: TimeScaling.from_duration("quintic", x), DURATION),
    ("TimeScaling.cubic", "duration", lambda x: TimeScaling.cubic(x), DURATION),
    ("TimeScaling.trapezoid", "accel_fraction", lambda x: TimeScaling.trapezoid(1.0, x), [*POSITIVE, 0.7]),
    ("TimeScaling", "profile", lambda x: TimeScaling(x, "cubic"), [*TRAJECTORY_ARG, CUBIC]),
    ("TimeScaling", "name", lambda x: TimeScaling(TS.profile, x), CHOICE),
    ("TimeScaling.along", "q0", lambda x: TS.along(x, QF), ANY_N),
    ("TimeScaling.sample", "t", lambda x: TS.sample(x), T_SAMPLE),
    ("Trajectory.sample", "t", lambda x: TRAJ.sample(x), T_SAMPLE),
    ("Trajectory.sample", "t", lambda x: CUBIC.sample(x), T_SAMPLE),
    ("Trajectory.sample", "t", lambda x: SEQ.sample(x), T_SAMPLE),
    ("Trajectory.sample_one_sided", "t", lambda x: TRAJ.sample_one_sided(x, "left"), T_SAMPLE),
    ("Trajectory.sample_one_sided", "side", lambda x: TRAJ.sample_one_sided(0.1, x), CHOICE),
    ("Trajectory.sample_one_sided", "side", lambda x: SEQ.sample_one_sided(0.1, x), CHOICE),
    ("Trajectory.resample", "rate_hz", lambda x: TRAJ.resample(x), RATE),
    ("Trajectory.resample", "rate_hz", lambda x: SEQ.resample(x), RATE),
    ("Trajectory.times", "rate_hz", lambda x: CUBIC.times(x), RATE),
    ("Trajectory.to_csv", "path", lambda x: TRAJ.to_csv(x), PATH),
    ("Trajectory.to_csv", "rate_hz", lambda x: TRAJ.to_csv("/nonexistent-dir-not-written/t.csv", x), RATE),
    (
        "Trajectory.to_csv",
        "joint_names",
        lambda x: TRAJ.to_csv("/nonexistent-dir-not-written/t.csv", joint_names=x),
        NAMES,
    ),
    (
        "Trajectory.to_csv",
        "derivatives",
        lambda x: TRAJ.to_csv("/nonexistent-dir-not-written/t.csv", derivatives=x),
        FLAG,
    ),
    ("Trajectory.to_csv", "path", lambda x: TRAJ.to_csv(x), ["/proc/not-writable/t.csv", "/"]),
    ("Trajectory.to_json", "path", lambda x: TRAJ.to_json(x), [p for p in PATH if p is not None]),
    ("Trajectory.to_json", "rate_hz", lambda x: TRAJ.to_json(None, x), RATE),
    ("Trajectory.to_json", "joint_names", lambda x: TRAJ.to_json(None, joint_names=x), NAMES),
    ("Trajectory.metrics", "samples_per_segment", lambda x: TRAJ.metrics(x), COUNT[:-1]),
    ("Trajectory.metrics", "samples_per_segment", lambda x: SEQ.metrics(x), COUNT[:-1]),
    ("Trajectory.extrema", "derivative", lambda x: TRAJ.extrema(x), [-1, 4, 1.0, "q", None, True]),
    ("Trajectory.acceleration_jumps", "tol", lambda x: TRAJ.acceleration_jumps(x), NONNEGATIVE),
    ("Trajectory.acceleration_jumps", "tol", lambda x: SEQ.acceleration_jumps(x), NONNEGATIVE),
    ("Metrics.within", "velocity_limit", lambda x: TRAJ.metrics().within(x), [v for v in LIMIT if v is not None]),
    ("Metrics.within", "rtol", lambda x: TRAJ.metrics().within(1.0, rtol=x), NONNEGATIVE),
    ("resample_times", "duration", lambda x: resample_times(x, 50.0), DURATION),
    ("resample_times", "rate_hz", lambda x: resample_times(1.0, x), RATE),
    ("write_csv", "traj", lambda x: write_csv(x, "/nonexistent-dir-not-written/t.csv"), TRAJECTORY_ARG),
    ("to_json", "traj", lambda x: to_json(x), TRAJECTORY_ARG),
    ("compute_metrics", "traj", lambda x: compute_metrics(x), TRAJECTORY_ARG),
    ("plot_trajectory", "traj", lambda x: plot_trajectory(x), TRAJECTORY_ARG),
    ("plot", "rate_hz", lambda x: CUBIC.plot(rate_hz=x), RATE),
    ("plot", "deg", lambda x: CUBIC.plot(deg=x), FLAG),
    ("plot", "joint_names", lambda x: CUBIC.plot(joint_names=x), NAMES),
    ("plot", "title", lambda x: CUBIC.plot(title=x), [1, b"t", ["t"]]),
    (
        "plot",
        "path",
        lambda x: CUBIC.plot(path=x),
        [12, b"x.png", "", "/proc/not-writable/x.png", "/tmp/x.unknown-format"],
    ),
    ("read_csv", "path", lambda x: read_csv(x, ["joint1"]), PATH),
    ("read_csv", "joint_names", lambda x: read_csv("/nonexistent.csv", x), ["joint1", [], [1], None, 5, [""]]),
    (
        "PiecewisePolynomial",
        "breaks",
        lambda x: PiecewisePolynomial(x, np.zeros((1, 1, 4))),
        [[0.0, math.nan], ["0", "1"], [0.0, 1j], [1.0, 0.0], None, [0.0, 0.0]],
    ),
    (
        "PiecewisePolynomial",
        "coeffs",
        lambda x: PiecewisePolynomial(np.array([0.0, 1.0]), x),
        [np.full((1, 1, 4), math.nan), np.zeros((1, 4)), [[["a"]]], np.full((1, 1, 4), 1j), None],
    ),
]

PARAMS = [
    pytest.param(call, field, value, id=f"{name}-{field}-{k}")
    for name, field, call, values in CASES
    for k, value in enumerate(values)
]


@pytest.mark.parametrize(("call", "field", "value"), PARAMS)
def test_bad_input_is_a_trajectory_error_naming_the_field(call, field, value):
    with pytest.raises(TrajectoryError) as info:
        call(value)
    assert info.value.field == field, str(info.value)
    assert str(info.value).startswith(f"{field}: ")


def test_there_are_many_bad_inputs():
    assert len(PARAMS) >= 600


def test_issue_examples():
    """The calls of the bug report: overflow, NaN samples, a rate in seconds."""
    with pytest.raises(TrajectoryError, match=r"^duration: must be <= 1e\+06 s, got 1e\+300"):
        plan_move(Q0, QF, profile="cubic", duration=1e300)
    with pytest.raises(TrajectoryError, match="^t: must be finite, got nan"):
        TRAJ.sample(math.nan)
    with pytest.raises(TrajectoryError, match=r"^rate_hz: must be finite and > 0 Hz, got 0"):
        TRAJ.resample(0)
    with pytest.raises(TrajectoryError, match=r"^duration: must be finite and > 0 s, got \(1\+0j\)"):
        CubicProfile(Q0, QF, 1.0 + 0j)
    with pytest.raises(TrajectoryError, match="^q0: expected real numbers"):
        plan_move(["0.1"] * 5, QF, arm=ARM)


def test_good_values_next_to_the_bad_ones_are_accepted():
    """What the lists above must not refuse: numpy scalars, ints, 0-d arrays, tuples."""
    assert CubicProfile(tuple(Q0), list(QF), np.float64(2.0)).duration == 2.0
    assert CubicProfile(Q0, QF, 2).duration == 2.0
    assert CubicProfile(Q0, QF, np.array(2.0), v0=0, vf=np.zeros(5)).duration == 2.0
    assert TRAJ.sample(np.float32(0.1)).q.shape == (5,)
    assert TRAJ.sample(1).q.shape == (5,)
    assert TRAJ.sample([0.0, 0.1]).q.shape == (2, 5)
    assert TRAJ.sample(-1.0).q.tolist() == TRAJ.q_start.tolist()  # clamped, as documented
    assert len(TRAJ.resample(np.int64(50))[0]) > 2
    assert MovePlanner(velocity_limit=1.0, acceleration_limit=1.0, n_joints=np.int64(3)).n_joints == 3
    assert TRAJ.metrics(np.int32(16)).duration == TRAJ.duration


def test_the_messages_quoted_in_the_docs(arm):
    """docs/trajectory.md quotes these messages word for word."""
    cases = [
        (lambda: CubicProfile(Q0, QF, 0.0), "duration: must be finite and > 0 s, got 0.0"),
        (lambda: CubicProfile(Q0, QF[:4], 1.0), "qf: expected 5 values (one per joint), got 4"),
        (
            lambda: TrapezoidProfile.from_limits(Q0, QF, [1.0, 1.0, -1.0, 1.0, 1.0], 1.0),
            "velocity_limit: entry 2 is -1.0; limits must be > 0",
        ),
        (lambda: TRAJ.resample(0), "rate_hz: must be finite and > 0 Hz, got 0"),
        (lambda: TRAJ.sample(math.nan), "t: must be finite, got nan"),
    ]
    for call, message in cases:
        with pytest.raises(TrajectoryError) as info:
            call()
        assert str(info.value) == message
    W2 = np.radians([[90.0, 60.0, 0.0, 0.0, 90.0], [90.0, 200.0, 0.0, 0.0, 90.0]])
    with pytest.raises(
        TrajectoryError,
        match=r"^waypoints: row 1, joint 2 = 3.49066 rad is outside the joint limits \[0, 3.14159\] rad$",
    ):
        plan_via(W2, arm=arm)
    with pytest.raises(TrajectoryError, match=r"^duration: 0.1 s is shorter than the 0.727672 s the limits allow$"):
        plan_move(
            np.radians([10.0, 30.0, 0.0, 20.0, 90.0]),
            np.radians([120.0, 90.0, -45.0, 60.0, 90.0]),
            arm=arm,
            duration=0.1,
        )
