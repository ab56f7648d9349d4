"""Forward kinematics and Jacobian speed: arm5_pin against raw Pinocchio, roboticstoolbox and ikpy.

Run: ``make bench`` or ``python benchmarks/bench_kinematics.py [--batch N] [--out FILE]``.

Single configurations: median time per call over repeated loops (arm5_pin and raw Pinocchio
timed in alternation). Batches: median wall time
for N configurations (default 1,000,000), reported as configurations per second. Everything is
measured in the same run, so the ratios are meaningful on a noisy machine; the absolute numbers
are not. Prints a markdown table and writes it to ``--out``.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import tempfile
import time
import timeit
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

from arm5_pin import Arm, _numba
from arm5_pin.kinematics.dh import paper_fk

warnings.filterwarnings("ignore")


def per_call_us(fn: Callable[[], object], number: int, repeat: int = 7) -> float:
    """Median over ``repeat`` loops of the time per call (us)."""
    fn()
    return statistics.median(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def paired_per_call_us(fns: dict[str, Callable[[], object]], number: int, repeat: int = 9) -> dict[str, float]:
    """Like :func:`per_call_us` for several functions timed in alternation, so that a busy
    moment of the machine affects all of them alike (their ratios are what matters)."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for f in fns.values():
        f()
    for _ in range(repeat):
        for k, f in fns.items():
            times[k].append(timeit.timeit(f, number=number) / number * 1e6)
    return {k: statistics.median(v) for k, v in times.items()}


def wall_s(fn: Callable[[], object], repeat: int = 3) -> float:
    """Median wall time of ``fn`` (s)."""
    fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def rtb_ets(arm: Arm):
    """The same DH table in roboticstoolbox, or None when it is not installed."""
    try:
        import roboticstoolbox as rtb
    except Exception:  # noqa: BLE001 - any import failure means "not installed here"
        return None
    links = [rtb.RevoluteDH(a=j.dh.a, alpha=j.dh.alpha, d=j.dh.d, offset=j.dh.theta_offset) for j in arm.params.joints]
    return rtb.DHRobot(links).ets()


def ikpy_chain(arm: Arm):
    """The URDF as an ikpy chain, or None when ikpy is not installed."""
    try:
        from ikpy.chain import Chain
    except Exception:  # noqa: BLE001
        return None
    with tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False) as f:
        f.write(arm.urdf)
    mask = [False] + [True] * arm.nq + [False]
    return Chain.from_urdf_file(f.name, base_elements=["base_link"], active_links_mask=mask)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1_000_000, help="configurations in the batch runs")
    parser.add_argument("--out", default="out/bench/kinematics.md", help="markdown file to write")
    args = parser.parse_args(argv)

    arm = Arm.default()
    model, data = arm.model, arm.data
    fid = model.getFrameId("tool0")
    rng = np.random.default_rng(0)
    q = arm.random_configuration(rng=rng)
    Q = rng.uniform(-np.pi, np.pi, size=(args.batch, 5))
    ets = rtb_ets(arm)
    chain = ikpy_chain(arm)
    LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def raw_fk() -> np.ndarray:
        pin.forwardKinematics(model, data, q)
        return pin.updateFramePlacement(model, data, fid).homogeneous

    print("measuring single configurations ...", file=sys.stderr)
    single: list[tuple[str, str, float | None]] = []
    fk = paired_per_call_us({"raw": raw_fk, "arm": lambda: arm.fk(q)}, 20000)
    raw_fk_us = fk["raw"]
    single.append(("FK", "raw Pinocchio (forwardKinematics + updateFramePlacement)", raw_fk_us))
    single.append(("FK", "arm5_pin Arm.fk", fk["arm"]))
    single.append(("FK", "roboticstoolbox ETS.eval", per_call_us(lambda: ets.eval(q), 5000) if ets else None))
    full = np.concatenate([[0.0], q, [0.0]])
    single.append(
        (
            "FK",
            "ikpy Chain.forward_kinematics",
            per_call_us(lambda: chain.forward_kinematics(full), 500) if chain else None,
        )
    )
    jac = paired_per_call_us(
        {"raw": lambda: pin.computeFrameJacobian(model, data, q, fid, LWA), "arm": lambda: arm.jacobian(q)}, 20000
    )
    raw_j_us = jac["raw"]
    single.append(("Jacobian", "raw Pinocchio computeFrameJacobian (LOCAL_WORLD_ALIGNED)", raw_j_us))
    single.append(("Jacobian", "arm5_pin Arm.jacobian", jac["arm"]))
    single.append(("Jacobian", "roboticstoolbox ETS.jacob0", per_call_us(lambda: ets.jacob0(q), 5000) if ets else None))

    print(f"measuring batches of {args.batch} configurations ...", file=sys.stderr)
    n = args.batch
    batches: list[tuple[str, float | None]] = []
    compiled = "compiled, numba" if _numba.ENABLED else "plain Python, no numba"
    batches.append((f"arm5_pin dh.paper_fk (the paper's m11..m34, {compiled})", wall_s(lambda: paper_fk(Q))))
    m = min(n, 200_000)  # the loop is linear in n: time a slice, scale up
    Qm = Q[:m]

    def pin_loop() -> None:
        out = np.empty((m, 4, 4))
        for k in range(m):
            pin.forwardKinematics(model, data, Qm[k])
            out[k] = pin.updateFramePlacement(model, data, fid).homogeneous

    batches.append((f"Pinocchio loop (timed on {m})", wall_s(pin_loop, repeat=1) * n / m))
    rtb_s = wall_s(lambda: ets.eval(Q)) if ets else None
    batches.append(("roboticstoolbox ETS.eval(Q), vectorised", rtb_s))

    # ---- report -----------------------------------------------------------------------
    lines = [
        f"# Kinematics benchmark ({platform.machine()}, Python {platform.python_version()}, "
        f"pin {pin.__version__}, numpy {np.__version__})",
        "",
        "Single configuration, median time per call:",
        "",
        "| quantity | implementation | time (us) | vs raw Pinocchio |",
        "|---|---|---:|---:|",
    ]
    for what, name, us in single:
        base = raw_fk_us if what == "FK" else raw_j_us
        lines.append(
            f"| {what} | {name} | {us:.3f} | {us / base:.2f}x |"
            if us is not None
            else f"| {what} | {name} | not installed | |"
        )
    lines += [
        "",
        f"Batch forward kinematics of {n:,} configurations (full 4x4 poses):",
        "",
        "| implementation | time (s) | M configs/s | vs roboticstoolbox vectorised |",
        "|---|---:|---:|---:|",
    ]
    for name, s in batches:
        if s is None:
            lines.append(f"| {name} | not installed | | |")
            continue
        ratio = f"{rtb_s / s:.2f}x" if rtb_s else ""
        lines.append(f"| {name} | {s:.3f} | {n / s / 1e6:.2f} | {ratio} |")

    fk_ratio = single[1][2] / raw_fk_us
    j_ratio = single[5][2] / raw_j_us
    best = batches[0][1]
    lines += [
        "",
        "Goals:",
        f"- Arm.fk at most 2x raw Pinocchio: {fk_ratio:.2f}x -> {'met' if fk_ratio <= 2 else 'NOT met'}",
        f"- Arm.jacobian at most 2x raw Pinocchio: {j_ratio:.2f}x -> {'met' if j_ratio <= 2 else 'NOT met'}",
    ]
    if rtb_s:
        lines.append(
            f"- batched FK at least 3x roboticstoolbox vectorised: {rtb_s / best:.2f}x -> "
            f"{'met' if rtb_s / best >= 3 else 'NOT met'}"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
