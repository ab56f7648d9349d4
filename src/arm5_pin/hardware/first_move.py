"""The first enabled move: from the pose the board knows, and one joint at a time on request.

Hobby servos report no position, so when the outputs switch on the board can only guess where
the arm is. The firmware remembers the last pose it commanded (in its EEPROM: saved on DISABLE
and while a pose is held) and ramps from it after ENABLE; when it remembers nothing (first use,
after an emergency stop) the first pose is taken at once, at the servos' full speed.
:func:`first_move` asks the board what it knows (POSE), lets the caller confirm a move from an
unknown pose, then enables and moves, all joints together or one after the other
(ENABLE_JOINTS: joint 1, then joints 1-2, ...), each waited for by the board's state.

Example (the emulated board: ``open_bridge("sim")``)::

    plan = first_move(bridge, q, duration=3.0, confirm=lambda msg: True)
    print(plan.source.name)   # UNKNOWN on a fresh emulated board
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import Arm5Error
from .protocol import Flag, PoseSource

log = logging.getLogger(__name__)


class FirstMoveRefused(Arm5Error):
    """The board does not know the arm's pose and the move was not confirmed; nothing moved."""


@dataclass(frozen=True)
class FirstMove:
    """What :func:`first_move` did.

    Attributes:
        source: What the board knew before: :class:`~arm5_pin.hardware.protocol.PoseSource`.
        q_from: The pose the move ramped from (rad), ``None`` when it was unknown (a jump).
        q: The pose moved to (rad).
        one_by_one: Whether the joints were enabled one at a time.
    """

    source: PoseSource
    q_from: np.ndarray | None
    q: np.ndarray
    one_by_one: bool


def unknown_pose_message(bridge: object) -> str:
    """The warning for a board that knows no pose (names the cause and what to do)."""
    return (
        "the board does not know where the arm is (it remembers no pose: first use, or an "
        "emergency stop since): the first pose is taken at once, at the servos' full speed. "
        "Put the arm near that pose by hand first, or enable one joint at a time (arm5 send --one-by-one)"
    )


def check_first_move(bridge: object, confirm: Callable[[str], bool] | None) -> PoseSource:
    """Before a first pose is sent (``jog``, ``run``, ``stream``): what the board knows, and when
    it knows no pose and its outputs are off, ``confirm`` with the warning.

    Raises:
        FirstMoveRefused: ``confirm`` said no (nothing was sent).
    """
    info = bridge.pose()  # type: ignore[attr-defined]
    if not info.known and confirm is not None and not confirm(unknown_pose_message(bridge)):
        raise FirstMoveRefused("the board does not know the arm's pose and the move was not confirmed: nothing moved")
    return info.source


def first_move(
    bridge: object,
    q: ArrayLike,
    duration: float,
    *,
    one_by_one: bool = False,
    confirm: Callable[[str], bool] | None = None,
    timeout: float = 120.0,
) -> FirstMove:
    """Enable the board and move to ``q`` (rad) in ``duration`` (s), gently where it can.

    The board ramps from the pose it outputs or remembers (:meth:`ServoBridge.pose`). When it
    knows none, ``confirm`` is called with a warning first (``None``: go on; returning
    ``False`` refuses). With ``one_by_one``, joint 1 is enabled and moved, then joints 1-2, and
    so on, each move waited for by the board's own state (flag ``MOVING``); otherwise the call
    returns once the move is sent.

    Raises:
        ServoRangeError: ``q`` outside the joint limits (nothing is sent).
        FirstMoveRefused: The pose is unknown and ``confirm`` said no (nothing is sent).
        BridgeError: From the bridge.
    """
    servo = bridge.servo  # type: ignore[attr-defined]
    q = servo.check_angles(np.asarray(q, dtype=float), field="q")
    info = bridge.pose()  # type: ignore[attr-defined]
    q_from = servo.angle_unchecked(np.array(info.pulse_us)) if info.known else None
    if not info.known and confirm is not None and not confirm(unknown_pose_message(bridge)):
        raise FirstMoveRefused("the board does not know the arm's pose and the move was not confirmed: nothing moved")
    if q_from is not None:
        log.info("ramping from the pose the board knows (%s): %s deg", info.source.name, np.degrees(q_from).round(1))
    bridge.enable()  # type: ignore[attr-defined]
    if not one_by_one:
        bridge.move_to(q, duration)  # type: ignore[attr-defined]
    else:
        for j in range(servo.n_joints):
            bridge.enable_joints(list(range(j + 1)))  # type: ignore[attr-defined]
            bridge.move_to(q, duration)  # type: ignore[attr-defined]
            st = bridge.wait_settled_status(timeout=timeout)  # type: ignore[attr-defined]
            log.info("%s enabled and at %.1f deg", servo.names[j], np.degrees(q[j]))
            if not st.flags & Flag.OUTPUTS_ON:
                break
    return FirstMove(info.source, q_from, q, one_by_one)
