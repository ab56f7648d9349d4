"""The panel's control loop rate with the torque margins on and off.

The panel's controller (:class:`arm5_pin.panel.PanelController`, 50 Hz) drives an SO-101 on the
emulated Feetech bus (six STS3215s, feedback read by every setpoint and every state poll) through
a slow back-and-forth joint move, while a second thread builds the page's state
(:meth:`PanelController.snapshot`) at the panel's broadcast rate, as the server does. The margins
(:class:`arm5_pin.hands_on.twin.MarginMonitor`: ``check_pose`` holding the commanded pose) are
computed in that thread, not in the control thread; the table shows what they cost the loop:

* ``off``: no servo models (the margins are not computed);
* ``0.2 s``: the panel's default (at most every 0.2 s, only when the pose changed);
* ``every state``: a computation for every snapshot (``margin_interval=0``).

Loop rate = control periods run / wall-clock seconds; the snapshot time is that of one page
state. The three sides alternate round by round in the same process, after one warm-up trial.

    PYTHONPATH=src python benchmarks/bench_panel_loop.py [--seconds 4] [--rounds 3] [--state-hz 20]
"""

from __future__ import annotations

import argparse
import threading
import time
from dataclasses import replace

import numpy as np
from _common import so101_params

from arm5_pin import ArmParams
from arm5_pin.hardware.feetech.driver import FeetechDriver
from arm5_pin.hardware.feetech_sim import FeetechBus
from arm5_pin.kinematics.model import Arm
from arm5_pin.panel import PanelController


def trial(params: ArmParams, side: str, seconds: float, state_hz: float) -> tuple[float, float, int]:
    """(loop rate Hz, median snapshot ms, margin computations) of one side."""
    bus = FeetechBus(params)
    bus.start()
    driver = FeetechDriver(bus.port, params)
    driver.open()
    arm = Arm(params)
    if side == "off":  # the same arm without servo models: no margins
        arm = Arm(replace(params, joints=tuple(replace(j, servo_model=None) for j in params.joints)))
    interval = 0.0 if side == "every state" else 0.2
    c = PanelController(driver, arm, heartbeat_timeout=60.0, margin_interval=interval)
    snaps: list[float] = []
    stop = threading.Event()

    def states() -> None:
        while not stop.is_set():
            t0 = time.perf_counter()
            c.snapshot()
            snaps.append(time.perf_counter() - t0)
            stop.wait(1.0 / state_hz)

    try:
        c.start()
        c.enable()
        c.set_speed(0.1)
        a, b = np.array(c.q_cmd), np.array(c.q_cmd)
        a[1], b[1] = -0.6, 0.6
        th = threading.Thread(target=states, daemon=True)
        th.start()
        k0, t0 = c.ticks, time.monotonic()
        end = t0 + seconds
        goal = a
        while time.monotonic() < end:
            c.heartbeat()
            if c._motion is None:
                c.move_joints(goal)
                goal = b if goal is a else a
            time.sleep(0.02)
        rate = (c.ticks - k0) / (time.monotonic() - t0)
        stop.set()
        th.join()
        n = 0 if c.margins is None else c.margins.computations
    finally:
        c.close()
        driver.close()
        bus.close()
    return rate, 1e3 * float(np.median(snaps)), n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--state-hz", type=float, default=20.0)
    args = ap.parse_args()
    params = so101_params()
    sides = ("off", "0.2 s", "every state")
    got: dict[str, list[tuple[float, float, int]]] = {s: [] for s in sides}
    trial(params, "off", 1.0, args.state_hz)  # warm-up (imports, first plans), not counted
    for r in range(args.rounds):
        order = sides if r % 2 == 0 else sides[::-1]
        for side in order:
            got[side].append(trial(params, side, args.seconds, args.state_hz))
    print(
        f"*Panel control loop (50 Hz asked), SO-101 on the emulated bus, page states at {args.state_hz:g} Hz, "
        f"{args.rounds} rounds of {args.seconds:g} s*\n"
    )
    print("| margins | loop Hz (min) | loop Hz (median) | one page state (ms) | margin computations/s |")
    print("|---|---:|---:|---:|---:|")
    for side in sides:
        rates = [g[0] for g in got[side]]
        snap = float(np.median([g[1] for g in got[side]]))
        comps = float(np.median([g[2] for g in got[side]])) / args.seconds
        print(f"| {side} | {min(rates):.1f} | {np.median(rates):.1f} | {snap:.2f} | {comps:.1f} |")


if __name__ == "__main__":
    main()
