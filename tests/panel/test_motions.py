"""The panel's motions on their own (no board, no control thread): each gives the next setpoint
from the commanded pose, ends, pauses, repeats and reports as the controller expects."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arm5_pin.motion.jog import JogController
from arm5_pin.panel import PanelError
from arm5_pin.panel.motions import JogMotion, Pace, TargetMotion, TrajectoryMotion

START = np.radians([90.0, 60.0, -30.0, 45.0, 90.0])


def _run(m, q, now=0.0, dt=0.02, limit=10_000):
    """Setpoints until the motion ends (``q`` is the commanded pose, advanced to each)."""
    out = []
    for k in range(limit):
        q_next = m.next_setpoint(q, now + k * dt)
        if q_next is None:
            return out
        out.append(q_next)
        q = q_next
    raise AssertionError("the motion did not end")


def test_a_target_motion_steps_each_joint_within_its_speed_and_ends_on_the_target(arm) -> None:
    pace = Pace(arm.velocity_limit, dt=0.02, speed=0.3)
    target = START + np.radians([10.0, -5.0, 0.0, 20.0, -1.0])
    m = TargetMotion(label="joints", target=target, pace=pace)
    Q = np.array(_run(m, START))
    steps = np.abs(np.diff(np.vstack([START, Q]), axis=0))
    assert (steps <= pace.step + 1e-12).all()
    assert np.array_equal(Q[-1], target)
    # the slowest joint sets the duration: 20 deg at 0.3 of its limit
    j = 3
    assert len(Q) == math.ceil(np.radians(20.0) / pace.step[j] - 1e-9)
    assert m.heading() is target and m.view() == {"kind": "target", "label": "joints", "paused": False}
    with pytest.raises(PanelError, match="nothing to pause"):
        m.pause()
    with pytest.raises(PanelError, match="nothing paused"):
        m.resume_point()


def test_a_change_of_speed_applies_to_the_target_motion_under_way(arm) -> None:
    pace = Pace(arm.velocity_limit, dt=0.02, speed=0.1)
    m = TargetMotion(target=START + 0.5, pace=pace)
    q1 = m.next_setpoint(START, 0.0)
    pace.speed = 0.4
    q2 = m.next_setpoint(q1, 0.02)
    np.testing.assert_allclose(q1 - START, arm.velocity_limit * 0.1 * 0.02)
    np.testing.assert_allclose(q2 - q1, arm.velocity_limit * 0.4 * 0.02)


def _jog(arm, keys, **kw):
    c = JogController(arm, START, rate_hz=50.0, linear_speed=0.03)
    c.held = set(keys)
    return JogMotion(jogger=c, arm=arm, direction=np.array([0.0, 0.0, 1.0]), jog_speed=0.03, dt=0.02, **kw)


def test_a_step_jog_moves_the_tool_by_its_length_and_ends(arm) -> None:
    m = _jog(arm, {"+z"}, remaining=0.004)
    Q = _run(m, START)
    d = arm.fk(Q[-1])[:3, 3] - arm.fk(START)[:3, 3]
    assert d[2] == pytest.approx(0.004, abs=1e-4) and abs(d[0]) < 1e-4 and abs(d[1]) < 1e-4
    assert len(Q) == math.ceil(0.004 / (0.03 * 0.02) - 1e-6)  # 0.6 mm per period, the last one short
    assert m.fault is None and not m.release()


def test_a_held_jog_ends_at_its_deadline_and_a_repeat_of_the_same_jog_extends_it(arm) -> None:
    m = _jog(arm, {"+z"}, deadline=0.1)
    assert m.release()
    assert not m.repeat("tool", m.direction, 1.0)  # another frame: a new jog
    assert not m.repeat("base", np.array([1.0, 0.0, 0.0]), 1.0)  # another direction
    assert m.deadline == 0.1
    assert len(_run(m, START, now=0.0, dt=0.02)) == 6  # t = 0, 0.02 .. 0.1
    m = _jog(arm, {"+z"}, deadline=0.1)
    assert m.repeat("base", m.direction.copy(), 0.2) and m.deadline == 0.2
    assert len(_run(m, START, now=0.0, dt=0.02)) == 11


def test_a_jog_that_cannot_move_ends_with_a_fault(arm) -> None:
    c = JogController(arm, START, rate_hz=50.0, linear_speed=0.03, scene=lambda q: False)  # all in collision
    c.held = {"+z"}
    m = JogMotion(jogger=c, arm=arm, direction=np.array([0.0, 0.0, 1.0]), jog_speed=0.03, dt=0.02)
    assert m.next_setpoint(START, 0.0) is None
    assert m.fault == "jog: the tool cannot move further that way (a collision)"
    m = _jog(arm, set())  # no key held: the jog logic does not move
    assert m.next_setpoint(START, 0.0) is None and "a joint limit or singularity" in m.fault


def _program(n=7):
    Q = START + np.linspace(0.0, 0.1, n)[:, None]
    return TrajectoryMotion(
        label="program p",
        Q=Q,
        program="p",
        starts=[0, 3],
        labels=["joint move to a", "gripper: close (placeholder)"],
        dt=0.02,
    )


def test_a_trajectory_streams_its_samples_then_ends_and_names_its_placeholder_steps() -> None:
    m = _program()
    Q = _run(m, START)
    np.testing.assert_array_equal(np.array(Q), m.Q[1:])
    assert m.events == ["program p: gripper: close (placeholder)"]
    v = m.view()
    assert v["progress"] == 1.0 and v["segment"] == 1 and v["segments"] == 2 and v["step"].startswith("gripper")


def test_a_paused_trajectory_holds_and_resumes_from_the_next_sample() -> None:
    m = _program()
    q = m.next_setpoint(START, 0.0)
    q = m.next_setpoint(q, 0.02)
    m.pause()
    assert m.next_setpoint(q, 0.04) is None and m.paused  # paused: no setpoint, not ended
    np.testing.assert_array_equal(m.resume_point(), m.Q[3])
    m.paused = False
    np.testing.assert_array_equal(m.next_setpoint(q, 0.06), m.Q[3])


def test_a_looping_program_runs_its_next_pass_and_says_so() -> None:
    m = _program(4)
    first = m.Q.copy()
    back = first[::-1].copy()
    m.loop, m.loop_plan = True, (back, [0], ["joint move to the start"])
    Q = np.array([m.next_setpoint(START, 0.02 * k) for k in range(8)])  # a loop does not end by itself
    np.testing.assert_array_equal(Q[:3], first[1:])
    np.testing.assert_array_equal(Q[3:6], back[1:])
    np.testing.assert_array_equal(Q[6:], back[1:3])
    assert m.loops_done == 2
    assert m.events == ["program p: gripper: close (placeholder)", "program p: pass 2", "program p: pass 3"]
