"""Helpers shared by the benchmark scripts (imported from their folder; not a benchmark itself).

* :data:`ROBOTS` / :data:`URDF_ARMS`: example-robot-data's UR5 and Panda, with their tool frames;
* :func:`judge` / :func:`time_solves`: IK answers judged by the script (position <= :data:`TOL_P`,
  orientation <= :data:`TOL_O`, within the joint limits) and timed call by call;
  :func:`time_alternated`: several solvers timed side by side, target by target, in rotating order;
* :func:`emit`: print a table and write it to a file if one is given.
"""

from __future__ import annotations

import importlib.util
import statistics
import subprocess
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


def time_alternated(
    arm: Arm, solvers: dict[str, Callable[[np.ndarray], np.ndarray | None]], targets: np.ndarray, judged: object = None
) -> list[dict]:
    """Rows as :func:`time_solves` gives them, for several solvers timed side by side: for each
    target every solver is called once, in an order that rotates from target to target, so that a
    busy machine slows every side alike. The times are the calling thread's CPU time per call
    (``time.thread_time``: what a solve costs, without the time the machine gave to other
    processes meanwhile; every solver here computes in the calling thread); ``wall_median_us`` and
    ``wall_p95_us`` give the wall clock. ``judged(q, T)`` -> (success, within, reached) judges an
    answer (default :func:`judge`). Returns one row per solver, in the order of ``solvers``."""
    judged = judged or (lambda q, T: judge(arm, q, T))
    names = list(solvers)
    for name in names:
        solvers[name](targets[0])  # warm-up (imports, compiled kernels)
    times = {name: [] for name in names}
    walls = {name: [] for name in names}
    counts = {name: [0, 0, 0] for name in names}
    for k, T in enumerate(targets):
        for i in range(len(names)):
            name = names[(k + i) % len(names)]
            w = time.perf_counter()
            t = time.thread_time()
            q = solvers[name](T)
            times[name].append(time.thread_time() - t)
            walls[name].append(time.perf_counter() - w)
            for j, v in enumerate(judged(q, T)):
                counts[name][j] += bool(v)
    n = len(targets)
    rows = []
    for name in names:
        ts, ws = np.array(times[name]), np.array(walls[name])
        rows.append(
            {
                "name": name,
                "success": counts[name][0] / n,
                "within": counts[name][1] / n,
                "reached": counts[name][2] / n,
                "median_us": float(np.median(ts)) * 1e6,
                "p95_us": float(np.percentile(ts, 95)) * 1e6,
                "max_us": float(ts.max()) * 1e6,
                "wall_median_us": float(np.median(ws)) * 1e6,
                "wall_p95_us": float(np.percentile(ws, 95)) * 1e6,
                "rate": n / float(ts.sum()),
            }
        )
    print(f"  {', '.join(names)}: done", file=sys.stderr)
    return rows


def emit(text: str, out: Path | None) -> None:
    """Print ``text`` and, if ``out`` is given, write it there (parent folders made) with a final newline."""
    print(text)
    if out:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n", encoding="utf-8")


ROOT = Path(__file__).resolve().parents[1]


def export_revision(rev: str, into: Path) -> Path:
    """``git archive`` of the project at revision ``rev``, unpacked into the folder ``into``; its
    ``src/``, to put first on ``PYTHONPATH`` so that a child process imports that revision."""
    into.mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True)
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive.stdout, check=True)
    return into / "src"


def so101_params(payload_kg: float = 0.2):  # noqa: ANN201 - ArmParams of whichever tree is imported
    """The SO-101 description of the Feetech tests (``tests/feetech/loopback.py``) with a payload (kg)."""
    from arm5_pin import ArmParams

    mod = sys.modules.get("feetech_loopback")
    if mod is None:
        spec = importlib.util.spec_from_file_location("feetech_loopback", ROOT / "tests" / "feetech" / "loopback.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules["feetech_loopback"] = mod
        spec.loader.exec_module(mod)
    return ArmParams.from_toml(mod.so101_toml(extra=f"\n[tool]\npayload_kg = {payload_kg}\n"))
