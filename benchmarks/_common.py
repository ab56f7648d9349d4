"""Helpers shared by the benchmark scripts (imported from their folder; not a benchmark itself).

* :data:`ROBOTS` / :data:`URDF_ARMS`: example-robot-data's UR5 and Panda, with their tool frames;
* :func:`judge` / :func:`time_solves`: IK answers judged by the script (position <= :data:`TOL_P`,
  orientation <= :data:`TOL_O`, within the joint limits) and timed call by call;
* :func:`emit`: print a table and write it to a file if one is given.
"""

from __future__ import annotations

import statistics
import sys
import sysconfig
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

from arm5_pin import Arm

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
#: label -> (URDF file, tool frame)
URDF_ARMS = {
    "UR5 (6 joints, tool0)": (ROBOTS / "ur_description/urdf/ur5_robot.urdf", "tool0"),
    "Panda (7 joints, panda_hand_tcp, fingers locked)": (
        ROBOTS / "panda_description/urdf/panda.urdf",
        "panda_hand_tcp",
    ),
}
TOL_P = 1e-6
TOL_O = 1e-6


def judge(arm: Arm, q: np.ndarray | None, T: np.ndarray) -> tuple[bool, bool, bool]:
    """(success, within limits, within tolerance whatever the limits) of an answer, measured here."""
    if q is None or not np.all(np.isfinite(q)):
        return False, False, False
    q = np.asarray(q, dtype=float)
    within = bool(np.all((q >= arm.lower - 1e-9) & (q <= arm.upper + 1e-9)))
    Tq = arm.fk(q)
    pe = float(np.linalg.norm(Tq[:3, 3] - T[:3, 3]))
    oe = float(np.linalg.norm(pin.log3(T[:3, :3] @ Tq[:3, :3].T)))
    reached = pe <= TOL_P and oe <= TOL_O
    return (reached and within), within, reached


def time_solves(arm: Arm, name: str, solve: Callable[[np.ndarray], np.ndarray | None], targets: np.ndarray) -> dict:
    """One row: ``solve`` called once per target (after one warm-up call), each answer judged.

    Keys: name, success / within / reached (fractions of the targets), median_us and p95_us
    (per call), rate (solves per second of solving time).
    """
    solve(targets[0])  # warm-up (imports, compiled kernels)
    times, ok, within, reached = [], 0, 0, 0
    for T in targets:
        t = time.perf_counter()
        q = solve(T)
        times.append(time.perf_counter() - t)
        s, w, r = judge(arm, q, T)
        ok += s
        within += w
        reached += r
    n = len(targets)
    print(f"  {name}: done", file=sys.stderr)
    return {
        "name": name,
        "success": ok / n,
        "within": within / n,
        "reached": reached / n,
        "median_us": statistics.median(times) * 1e6,
        "p95_us": float(np.percentile(times, 95)) * 1e6,
        "rate": n / sum(times),
    }


def emit(text: str, out: Path | None) -> None:
    """Print ``text`` and, if ``out`` is given, write it there (parent folders made) with a final newline."""
    print(text)
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n", encoding="utf-8")
