"""Jog loop benchmark: key to the first changed servo pulse, and the host's resolved-rate step.

Two numbers, measured in one run:

- **key to pulse**: scripted key presses drive :class:`~arm5_pin.hands_on.session.JogSession`
  against the firmware on the emulated board. Three parts: the host's (the key's time to the
  first STREAM frame being written: the IK step and the limit checks) by the host clock; the
  line's (the frame's bytes x 10 bits / baud); the board's (the frame's delimiter reaching
  USART0 to the rising edge of the first pulse whose width changed: the frame handler writes
  the first ramp step for the next PWM period, so at most one period) by the emulated 16 MHz clock,
  from the harness's log. Goal: within two PWM periods (40 ms).
- **host step**: :meth:`JogController.step` (one resolved-rate step in Cartesian mode with its
  limit checks) and :func:`arm5_pin.ik.jog_step` alone, timed over many calls. Goal: < 1 ms.

The emulator runs slower than real time on a loaded machine; each part is timed by the clock
it runs on, so the sum is what a real board would see with this host.

    PYTHONPATH=src python benchmarks/bench_jog.py [--presses 10] [--steps 2000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from arm5_pin import Arm
from arm5_pin.hands_on import JogSession, ScriptedKeys, start_pose
from arm5_pin.hardware.ports import open_bridge
from arm5_pin.hardware.protocol import Command, encode_frame, stream_data
from arm5_pin.ik import jog_step
from arm5_pin.motion.jog import JogController, KeyEvent

START = np.radians([90.0, 60.0, -30.0, 45.0, 90.0])


def host_steps(arm: Arm, n: int) -> tuple[np.ndarray, np.ndarray]:
    c = JogController(arm, START, linear_speed=0.01)
    c.held.add("+x")
    for _ in range(50):  # warm up (first calls compile and cache)
        c.step()
    t_ctrl = np.empty(n)
    for k in range(n):
        if k % 200 == 0:  # stay in the workspace: turn around
            c.held.symmetric_difference_update({"+x", "-x"})
        t = time.perf_counter()
        c.step()
        t_ctrl[k] = time.perf_counter() - t
    t_rate = np.empty(n)
    q = START.copy()
    for k in range(n):
        t = time.perf_counter()
        jog_step(arm, q, [0.01, 0.0, 0.0], dt=0.02)
        t_rate[k] = time.perf_counter() - t
    return t_ctrl, t_rate


def key_to_pulse(arm: Arm, presses: int) -> tuple[np.ndarray, float, np.ndarray]:
    br = open_bridge("sim")
    try:
        q0 = start_pose(br, START)
        keys = []
        for k in range(presses):
            key = "w" if k % 2 == 0 else "s"
            t = 0.5 + 1.5 * k + 0.013 * k  # not aligned with the 20 ms period
            keys += [KeyEvent(t, key, True), KeyEvent(t + 0.3, key, False)]
        c = JogController(arm, q0, linear_speed=0.03)
        rep = JogSession(br, c, ScriptedKeys(keys), tail=0.5).run()
        end = time.monotonic() + 30.0  # let the emulated clock pass the last frame by 0.1 s
        while True:
            trace = br.board.pulses()
            if time.monotonic() > end or trace.t_rise.max() > trace.delimiters.max() + 0.1:
                break
            time.sleep(0.1)
        ticks = [int(t) for t in br.servo.ticks(START)]
        line = len(encode_frame(1, Command.STREAM, stream_data(1, 20, ticks))) * 10 / br.info.baud
    finally:
        br.close()
    down = [t for t, _, d in rep.key_times if d]
    sched = [e.t for e in keys if e.down]
    host = []
    for ts in sched:
        after = [s for s in rep.send_times if s >= ts]
        host.append(after[0] - ts)
    # board: first STREAM frame of each press = first delimiter after an idle gap
    r = trace.delimiters
    # (the emulated clock runs slower than the host's: an idle gap of 1.2 s may be 0.3 s here)
    starts = [r[0]] + [r[i] for i in range(1, len(r)) if r[i] - r[i - 1] > 0.08]
    starts = starts[-presses:]  # the enable/first pose frames come before the presses
    board = []
    for t_frame in starts:
        first = np.inf
        for pin in sorted(set(trace.pin.tolist())):
            t, w = trace.on(pin)
            before = w[t < t_frame]
            if before.size == 0:
                continue
            # a change of at least one tick (0.5 us; the trace jitters by 1/16 us)
            after = np.flatnonzero((t >= t_frame) & (np.abs(w - np.median(before[-3:])) > 0.45))
            if after.size:
                first = min(first, t[after[0]])
        board.append(first - t_frame)
    assert len(down) == presses
    return np.array(host), line, np.array(board)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presses", type=int, default=8, help="key presses (default 8)")
    ap.add_argument("--steps", type=int, default=2000, help="host steps timed (default 2000)")
    args = ap.parse_args()
    arm = Arm.default()
    t_ctrl, t_rate = host_steps(arm, args.steps)
    host, line, board = key_to_pulse(arm, args.presses)
    total = host + line + board
    ok = np.isfinite(total)
    if not ok.all():
        print(f"({int((~ok).sum())} of {len(total)} presses had no changed pulse in the trace and are left out)")
    board, host, total = board[ok], host[ok], total[ok]
    rows = [
        ("host step, JogController.step (ms)", t_ctrl, "< 1"),
        ("host step, ik.jog_step (ms)", t_rate, "< 1"),
        ("key -> STREAM frame written, host clock (ms)", host, ""),
        ("frame on the line at the baud rate (ms)", np.array([line]), ""),
        ("frame -> first changed pulse, emulated clock (ms)", board, ""),
        ("key -> first changed pulse (ms)", total, "<= 40"),
    ]
    print("| measurement | median | p95 | max | goal |")
    print("|---|---|---|---|---|")
    for name, x, goal in rows:
        x = x * 1e3
        print(f"| {name} | {np.median(x):.3f} | {np.percentile(x, 95):.3f} | {x.max():.3f} | {goal} |")
    print(f"\n{args.presses} key presses, {args.steps} host steps")


if __name__ == "__main__":
    main()
