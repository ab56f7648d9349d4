"""A PNG of the arm at one configuration: the viewer's scene, screenshotted by headless chromium.

It sits above both :mod:`~arm5_pin.viz.viewer` (the scene) and :mod:`~arm5_pin.viz.browser`
(the screenshot), so neither imports the other's caller.

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> render_png(Arm.default(), np.radians([0, 60, -30, -30, 0]), "out/arm.png")  # doctest: +SKIP
    PosixPath('out/arm.png')
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..kinematics.model import Arm
from .viewer import ArmViewer


def render_png(
    arm: Arm,
    q: np.ndarray | Sequence[float],
    path: str | Path,
    width: int = 800,
    height: int = 600,
    frames: bool = False,
) -> Path:
    """A PNG of the arm at ``q`` (rad), ``width`` x ``height`` px, rendered by headless chromium.

    Starts a viewer (and its 127.0.0.1 server) for the time of the call. ``frames`` also
    draws the DH frames. Missing parent folders of ``path`` are created.
    """
    q = arm.check_q(q, field="q")
    with ArmViewer(arm, q=q, frames=frames) as viewer:
        return viewer.save_png(path, width=width, height=height)
