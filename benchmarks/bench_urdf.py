"""URDF arms: ``Arm.fk`` / ``Arm.jacobian`` against raw Pinocchio on the same model (UR5, Panda).

Run: ``make bench`` or ``python benchmarks/bench_urdf.py [--out FILE]``.

The URDFs come from example-robot-data. "raw Pinocchio" is the shortest Pinocchio code for
the same result on the same reduced model: ``forwardKinematics`` + ``updateFramePlacement``
(``.homogeneous``) for FK, ``computeFrameJacobian`` (``LOCAL_WORLD_ALIGNED``) for the
Jacobian. The functions take turns on blocks of 1,000 random configurations within the
limits (see :func:`paired_us`), so that the ratio is meaningful on a busy machine. Goal: at
most 1.5x raw Pinocchio. Prints a markdown table and writes it to ``--out``.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
from _common import URDF_ARMS, emit

from arm5_pin import Arm

warnings.filterwarnings("ignore")

GOAL = 1.5


def paired_us(fns: dict[str, Callable[[np.ndarray], object]], Q: np.ndarray, repeat: int = 21) -> dict[str, float]:
    """Time per call (us): the median over ``repeat`` rounds of the fastest of 5 passes over blocks of ``Q``.

    The functions take turns block by block (100 configurations), so that a busy moment of
    the shared machine hits all of them alike; the fastest pass of a round drops such moments.
    """
    times: dict[str, list[float]] = {k: [] for k in fns}
    for f in fns.values():
        for q in Q[:10]:
            f(q)
    blocks = [Q[i : i + 100] for i in range(0, len(Q), 100)]
    for _ in range(repeat):
        best = {k: [float("inf")] * len(blocks) for k in fns}
        for _ in range(5):
            for b, block in enumerate(blocks):
                for k, f in fns.items():
                    t = time.perf_counter()
                    for q in block:
                        f(q)
                    best[k][b] = min(best[k][b], time.perf_counter() - t)
        for k in fns:
            times[k].append(sum(best[k]) / len(Q) * 1e6)
    return {k: statistics.median(v) for k, v in times.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1000, help="configurations per round")
    parser.add_argument("--out", type=Path, help="also write the table to this file")
    args = parser.parse_args(argv)

    lines = [
        f"URDF arms, time per call (us) over {args.samples} random configurations (median of 21 rounds); "
        f"Python {platform.python_version()}, pin {pin.__version__}",
        "",
        "| arm | call | arm5_pin | raw Pinocchio | ratio | goal <= 1.5x |",
        "|---|---|---:|---:|---:|---|",
    ]
    ok = True
    for label, (path, tip) in URDF_ARMS.items():
        arm = Arm.from_urdf(path, tip=tip)
        model, data = arm.model, arm.model.createData()
        fid = arm.frame_id(arm.tool_frame)
        Q = arm.random_configuration(args.samples, rng=0)
        # the same answers first
        for q in Q[:20]:
            pin.forwardKinematics(model, data, q)
            assert np.allclose(arm.fk(q), pin.updateFramePlacement(model, data, fid).homogeneous, atol=1e-14)
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            assert np.allclose(arm.jacobian(q), J, atol=1e-14)

        def raw_fk(q: np.ndarray, model: pin.Model = model, data: pin.Data = data, fid: int = fid) -> np.ndarray:
            pin.forwardKinematics(model, data, q)
            return pin.updateFramePlacement(model, data, fid).homogeneous

        def raw_jac(q: np.ndarray, model: pin.Model = model, data: pin.Data = data, fid: int = fid) -> np.ndarray:
            return pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)

        fk = paired_us({"arm": arm.fk, "raw": raw_fk}, Q)
        jac = paired_us({"arm": arm.jacobian, "raw": raw_jac}, Q)
        for call, t in (("fk (4x4)", fk), ("jacobian (6xn)", jac)):
            ratio = t["arm"] / t["raw"]
            ok &= ratio <= GOAL
            lines.append(
                f"| {label} | {call} | {t['arm']:.2f} | {t['raw']:.2f} | {ratio:.2f}x | "
                f"{'yes' if ratio <= GOAL else 'NO'} |"
            )
    emit("\n".join(lines), args.out)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
