"""The first enabled move: from the pose the hardware knows, and one joint at a time on request.

Hobby servos report no position, so when the outputs switch on the board can only guess where
the arm is. The Mega2560 firmware remembers the last pose it commanded (in its EEPROM: saved on
DISABLE and while a pose is held) and ramps from it after ENABLE; when it remembers nothing
(first use, after an emergency stop) the first pose is taken at once, at the servos' full speed.
:func:`first_move` asks the driver what it knows
(:meth:`~arm5_pin.hardware.driver.ServoDriver.last_pose`), lets the caller confirm a move from
an unknown pose, then enables and moves, all joints together or one after the other (joint 1,
then joints 1-2, ...: :meth:`~arm5_pin.hardware.driver.ServoDriver.enable` with ``joints``),
each waited for by the hardware's state.

Example (the emulated board: ``open_bridge("sim")``)::

    plan = first_move(bridge, q, duration=3.0, confirm=lambda msg: True)
    print(plan.source.name)   # UNKNOWN on a fresh emulated board
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import Arm5Error
from .protocol import PoseSource

if TYPE_CHECKING:
    from .driver import ServoDriver

log = logging.getLogger(__name__)


class FirstMoveRefused(Arm5Error):
    """The board does not know the arm's pose and the move was not confirmed; nothing moved."""


@dataclass(frozen=True)
class FirstMove:
    """What :func:`first_move` did.

    Attributes:
        source: What the hardware knew before (:class:`~arm5_pin.hardware.protocol.PoseSource`):
            the pose it outputs (``COMMANDED``), one it knows with the outputs off
            (``REMEMBERED``), or none (``UNKNOWN``).
        q_from: The pose the move ramped from (rad), ``None`` when it was unknown (a jump).
        q: The pose moved to (rad).
        one_by_one: Whether the joints were enabled one at a time.
    """

    source: PoseSource
    q_from: np.ndarray | None
    q: np.ndarray
    one_by_one: bool


def unknown_pose_message(driver: object = None) -> str:
    """The warning for a board that knows no pose (names the cause and what to do)."""
    return (
        "the board does not know where the arm is (it remembers no pose: first use, or an "
        "emergency stop since): the first pose is taken at once, at the servos' full speed. "
        "Put the arm near that pose by hand first, or enable one joint at a time (arm5 send --one-by-one)"
    )


def known_pose(driver: ServoDriver) -> tuple[PoseSource, np.ndarray | None]:
    """What the hardware knows of the arm's pose: where it comes from, and the pose (rad)."""
    q = driver.last_pose()
    if q is None:
        return PoseSource.UNKNOWN, None
    st = driver.joint_state()
    held = st.enabled and st.q_command is not None
    return (PoseSource.COMMANDED if held else PoseSource.REMEMBERED), q


def check_first_move(driver: ServoDriver, confirm: Callable[[str], bool] | None) -> PoseSource:
    """Before a first pose is sent (``jog``, ``run``, ``stream``): what the hardware knows, and
    when it knows no pose, ``confirm`` with the warning.

    Raises:
        FirstMoveRefused: ``confirm`` said no (nothing was sent).
    """
    source, _ = known_pose(driver)
    if source == PoseSource.UNKNOWN and confirm is not None and not confirm(unknown_pose_message(driver)):
        raise FirstMoveRefused("the board does not know the arm's pose and the move was not confirmed: nothing moved")
    return source


def first_move(
    driver: ServoDriver,
    q: ArrayLike,
    duration: float,
    *,
    one_by_one: bool = False,
    confirm: Callable[[str], bool] | None = None,
    timeout: float = 120.0,
) -> FirstMove:
    """Enable the hardware and move to ``q`` (rad) in ``duration`` (s), gently where it can.

    The hardware ramps from the pose it outputs or remembers
    (:meth:`~arm5_pin.hardware.driver.ServoDriver.last_pose`). When it knows none, ``confirm``
    is called with a warning first (``None``: go on; returning ``False`` refuses). With
    ``one_by_one``, joint 1 is enabled and moved, then joints 1-2, and so on, each move waited
    for by the hardware's own state
    (:meth:`~arm5_pin.hardware.driver.ServoDriver.wait_settled`); otherwise the call returns once
    the move is sent.

    Raises:
        ServoRangeError: ``q`` outside the joint limits (nothing is sent).
        FirstMoveRefused: The pose is unknown and ``confirm`` said no (nothing is sent).
        DriverError: From the driver.
    """
    limits = driver.limits
    q = limits.check(q, field="q")
    source, q_from = known_pose(driver)
    if source == PoseSource.UNKNOWN and confirm is not None and not confirm(unknown_pose_message(driver)):
        raise FirstMoveRefused("the board does not know the arm's pose and the move was not confirmed: nothing moved")
    if q_from is not None:
        log.info("ramping from the pose the board knows (%s): %s deg", source.name, np.degrees(q_from).round(1))
    if not one_by_one:
        driver.enable()
        driver.move_to(q, duration)
    else:
        for j in range(limits.n_joints):
            driver.enable(list(range(j + 1)))
            driver.move_to(q, duration)
            st = driver.wait_settled(timeout=timeout)
            log.info("%s enabled and at %.1f deg", limits.names[j], np.degrees(q[j]))
            if st.q_command is None or np.isnan(st.q_command[j]):  # the outputs went off
                break
    return FirstMove(source, q_from, q, one_by_one)
