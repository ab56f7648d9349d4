"""The paper's data as printed: Table 1 (mm, deg), Table 2 (10^3 mm/s, 10^3 deg/s), the stated
joint rate and theta5, and the four cases' joint angles recovered from Table 2.

This module is one of the edges where the paper's own units appear, and every name says
which: Table 1 is kept in mm and degrees as printed, Table 2 in its printed units (linear
velocity in units of 10^3 mm/s, angular velocity in units of 10^3 deg/s). The functions
return SI (m, rad).

Example:
    >>> np.round(np.degrees(recovered_cases()[0]), 1)
    array([ 36. ,  70. , -45.1,  54. ,  90. ])
    >>> table1_geometry().a2
    0.105
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..description.params import ArmParams
from ..kinematics import dh

#: Table 1 as printed: (link, a_i [mm], alpha_i [deg], d_i [mm]); theta_i is the joint variable.
TABLE1_MM_DEG: tuple[tuple[int, float, float, float], ...] = (
    (1, 0.0, 90.0, 105.0),
    (2, 105.0, 0.0, 0.0),
    (3, 100.0, 0.0, 0.0),
    (4, 0.0, 90.0, 0.0),
    (5, 0.0, 0.0, 150.0),
)

#: Columns of Table 2.
TABLE2_COLUMNS = ("vx", "vy", "vz", "wx", "wy", "wz")

#: Table 2 as printed: rows = cases 1..4; columns vx, vy, vz in units of 10^3 mm/s and
#: wx, wy, wz in units of 10^3 deg/s (the paper's headers).
TABLE2_PRINTED = np.array(
    [
        [-4.793, 3.286, 13.178, 0.051, -0.037, 0.016],
        [0.625, -5.082, 12.429, -0.003, 0.063, 0.016],
        [-4.004, 3.517, 12.618, 0.045, -0.045, 0.016],
        [-3.131, 3.890, 12.252, 0.035, -0.053, 0.016],
    ]
)
TABLE2_PRINTED.flags.writeable = False

#: Half a unit of the last printed digit (printed units): the largest rounding error.
PRINT_PRECISION = 0.0005

#: The joint velocity the paper states for Table 2 (deg/s), for every joint.
JOINT_RATE_DEG_S = 20.0

#: theta5 in every case (deg): "the fifth joint of the robotic arm was constant (90 deg)".
THETA5_DEG = 90.0

#: The four cases' joint angles recovered from Table 2 by :func:`arm5_pin.paper.table2.recover_cases` (deg,
#: theta1..theta5), rounded to 0.001 deg. A test recomputes them.
RECOVERED_CASES_DEG = np.array(
    [
        [35.974, 70.045, -45.072, 54.048, 90.0],
        [164.636, 90.581, -65.944, 53.708, 90.0],
        [26.892, 84.179, -58.285, 52.207, 90.0],
        [15.335, 94.281, -68.445, 52.325, 90.0],
    ]
)
RECOVERED_CASES_DEG.flags.writeable = False

#: The same joint rate in rad/s (0.349 rad/s): what the physically correct table uses.
JOINT_RATE_RAD_S = math.radians(JOINT_RATE_DEG_S)


def table1_geometry() -> dh.PaperGeometry:
    """Table 1's free lengths converted to SI (m): d1, a2, a3, d5."""
    rows = {link: (a, d) for link, a, _alpha, d in TABLE1_MM_DEG}
    return dh.PaperGeometry(d1=rows[1][1] / 1e3, a2=rows[2][0] / 1e3, a3=rows[3][0] / 1e3, d5=rows[5][1] / 1e3)


def table1_dh_table() -> np.ndarray:
    """Table 1 as an ``(5, 4)`` SI DH table ``(a [m], alpha [rad], d [m], theta_offset [rad])``."""
    return np.array([[a / 1e3, math.radians(alpha), d / 1e3, 0.0] for _l, a, alpha, d in TABLE1_MM_DEG])


def recovered_cases() -> np.ndarray:
    """The four cases of Table 2 as joint angles, ``(4, 5)`` rad (theta5 = pi/2).

    These are the start/goal configurations behind the paper's Figures 3 and 4; see
    :data:`RECOVERED_CASES_DEG` and :func:`arm5_pin.paper.table2.recover_cases`.
    """
    return np.radians(RECOVERED_CASES_DEG)


def table1_params() -> ArmParams:
    """The default description with its DH rows set from :data:`TABLE1_MM_DEG` (they agree)."""
    table = table1_dh_table()
    return ArmParams.default().with_dh(
        lambda i, row: dataclasses.replace(row, a=float(table[i, 0]), alpha=float(table[i, 1]), d=float(table[i, 2]))
    )
