"""Feetech bus benchmark on the emulated STS3215 bus: setpoint rate for six servos, key -> goal latency.

Measures, in one run on the emulated bus (``arm5_pin.hardware.feetech_sim``: one STS3215 per
joint of the SO-101 behind a pseudo-terminal, real-time clock):

- the setpoint rate of six servos, back to back, for four ways of sending a setpoint:
  the driver's (one SYNC_WRITE of goal position/time/speed, then one SYNC_READ of the feedback
  block: position, speed, load, voltage, temperature, status, moving, current), the vendor
  SDK doing the same cycle (``GroupSyncWrite`` + ``GroupSyncRead``), one WRITE and one READ per
  servo (twelve exchanges), and a SYNC_WRITE alone (no feedback); in alternating rounds, so
  that every way sees the same load of the machine;
- the rate of a paced stream (:meth:`FeetechDriver.stream` at the rate asked for);
- the latency from a jog key going down to the new goal in the servo's goal register: the jog
  controller's step (resolved-rate IK) and the driver's :meth:`~FeetechDriver.send_setpoint`
  (a key that goes down while the arm is still starts a period at once), measured until the
  emulated servo's register holds the new goal.

The line limit beside each rate is the rate a 1 Mbaud line carries when it does nothing else:
(instruction bytes + status bytes) x 10 bits / baud per setpoint. A pseudo-terminal does not
pace bytes at the baud rate, so the measured rates show the host's and the emulator's cost;
a real bus adds the line time and each servo's return delay.

    PYTHONPATH=src python benchmarks/bench_bus.py [--rounds 5] [--n 200]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sysconfig
import time
from pathlib import Path

import numpy as np

from arm5_pin import Arm
from arm5_pin.description import ArmParams
from arm5_pin.hardware.feetech.driver import FEEDBACK_SIZE, FEEDBACK_START, GOAL_SIZE, GOAL_START, FeetechDriver
from arm5_pin.hardware.feetech.protocol import STS3215
from arm5_pin.hardware.feetech_sim import FeetechBus as EmulatedBus
from arm5_pin.motion.jog import JogController, KeyEvent

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data/robots"
SO101 = ROBOTS / "so_arm_description/urdf/so101.urdf"
BAUD = 1_000_000


def so101_params() -> ArmParams:
    chain = ArmParams.from_urdf(SO101, tip="moving_jaw_so101_v1_link")
    parts = [
        f'[arm]\nname = "so101"\n[urdf]\nfile = "{SO101}"\ntip = "moving_jaw_so101_v1_link"\n',
        "[bus]\nbaud = 1000000\ntimeout_ms = 100\n",
    ]
    for k, j in enumerate(chain.joints):
        lo = math.floor(2048 + j.limits.lower * 4096 / (2 * math.pi)) - 4
        hi = math.ceil(2048 + j.limits.upper * 4096 / (2 * math.pi)) + 4
        parts.append(
            f'[servos.{j.name}]\nbus = "feetech"\nid = {k + 1}\nmodel = "STS3215"\nzero_tick = 2048\n'
            f"min_tick = {lo}\nmax_tick = {hi}\n"
        )
    return ArmParams.from_toml("\n".join(parts))


def line_limit_hz(nbytes: int) -> float:
    return BAUD / 10.0 / nbytes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5, help="alternating rounds (default 5)")
    ap.add_argument("--n", type=int, default=200, help="setpoints per way and round (default 200)")
    ap.add_argument("--keys", type=int, default=40, help="jog key presses (default 40)")
    args = ap.parse_args()

    params = so101_params()
    sim = EmulatedBus(params)
    port = sim.start()
    n = params.n_joints
    ids = list(range(1, n + 1))
    rng = np.random.default_rng(1)
    try:
        import scservo_sdk as scs

        with FeetechDriver(port, params) as arm:
            arm.enable()
            bus = arm.bus
            q0 = np.zeros(n)
            goal = arm.ticks(q0)

            def ours_sync() -> None:
                arm.send_setpoint(q0, 0.01)

            def ours_write_only() -> None:
                arm._write_goals(goal, np.full(n, 1000.0))  # the driver's SYNC_WRITE, no feedback

            def ours_each() -> None:
                for sid in ids:
                    bus.write(sid, STS3215["goal_position"], int(goal[sid - 1]))
                for sid in ids:
                    bus.read_bytes(sid, FEEDBACK_START, FEEDBACK_SIZE)

            sizes = {
                "driver: SYNC_WRITE + SYNC_READ": (8 + n * (1 + GOAL_SIZE)) + (8 + n) + n * (6 + FEEDBACK_SIZE),
                "vendor SDK: GroupSyncWrite + GroupSyncRead": (8 + n * (1 + GOAL_SIZE))
                + (8 + n)
                + n * (6 + FEEDBACK_SIZE),
                "per servo: WRITE + READ (x6)": n * ((7 + 2) + 6) + n * (8 + 6 + FEEDBACK_SIZE),
                "driver: SYNC_WRITE only": 8 + n * (1 + GOAL_SIZE),
            }
            # the vendor SDK on the same port, between our rounds (our bus is idle meanwhile)
            sdk_port = scs.PortHandler(port)
            sdk_port.setBaudRate(BAUD)
            ph = scs.PacketHandler(0)
            gw = scs.GroupSyncWrite(sdk_port, ph, GOAL_START, GOAL_SIZE)
            gr = scs.GroupSyncRead(sdk_port, ph, FEEDBACK_START, FEEDBACK_SIZE)
            for sid in ids:
                t = int(goal[sid - 1])
                gw.addParam(sid, [t & 0xFF, t >> 8, 0, 0, 0xE8, 0x03])
                gr.addParam(sid)

            sdk_reads = {"cycles": 0, "failed": 0}

            def sdk_sync() -> None:
                # the SDK does not retry: a read that times out (its timeout is a few tens of ms,
                # which a loaded machine can exceed) is counted and the cycle repeated, as the
                # driver's own bus retries an exchange
                for _ in range(5):
                    sdk_reads["cycles"] += 1
                    gw.txPacket()
                    if gr.txRxPacket() == scs.COMM_SUCCESS:
                        return
                    sdk_reads["failed"] += 1
                    sdk_port.clearPort()
                raise RuntimeError("the vendor SDK's sync read failed five times in a row")

            ways = {
                "driver: SYNC_WRITE + SYNC_READ": ours_sync,
                "vendor SDK: GroupSyncWrite + GroupSyncRead": sdk_sync,
                "per servo: WRITE + READ (x6)": ours_each,
                "driver: SYNC_WRITE only": ours_write_only,
            }
            times: dict[str, list[float]] = {k: [] for k in ways}
            names = list(ways)
            for r in range(args.rounds):
                order = names[r % len(names) :] + names[: r % len(names)]
                for name in order:
                    fn = ways[name]
                    for _ in range(5):
                        fn()
                    t = time.perf_counter()
                    for _ in range(args.n):
                        fn()
                    times[name].append((time.perf_counter() - t) / args.n)
                    arm.stop()  # the live stream ends: the host's watchdog stays quiet meanwhile
            arm.stop()
            sdk_port.ser.close()

            # a paced stream at 100 and 200 Hz
            streams = []
            for rate in (100.0, 200.0):
                t = np.arange(0.0, 2.0, 1.0 / rate)
                q = np.zeros((len(t), n))
                q[:, 0] = 0.3 * np.sin(2 * np.pi * 0.5 * t)
                arm.move_to(q[0], 0.2)
                arm.wait_settled()
                rep = arm.stream((t, q), rate)
                streams.append((rate, rep))

            # key -> goal latency: a key that goes down while the arm is still starts a period at
            # once (as JogSession does): the controller's step, the setpoint, the servo's register
            ctrl = JogController(Arm(params), np.array([0, 0.3, -0.3, 0.3, 0, 0.2]), rate_hz=50.0)
            arm.move_to(ctrl.q, 0.3)
            arm.wait_settled()
            servo = sim.servo(1)
            latencies = []
            for _ in range(args.keys):
                time.sleep(rng.uniform(0, ctrl.dt))
                before = servo.get("goal_position")
                key = "a"  # +y of the base: the base yaw (joint 1) turns on
                down = time.perf_counter()
                ctrl.handle(KeyEvent(0.0, key, True))
                step = ctrl.step()
                arm.send_setpoint(step.q, ctrl.dt)
                end = down + 1.0
                while servo.get("goal_position") == before and time.perf_counter() < end:
                    time.sleep(0.0001)
                latencies.append(time.perf_counter() - down)
                assert servo.get("goal_position") != before, "the key did not change the goal"
                ctrl.handle(KeyEvent(0.0, key, False))
                arm.stop(halt=False)  # the key is up: hold the last goal
    finally:
        sim.close()

    print(f"## Feetech bus, {n} STS3215 servos (emulated bus on a pty, {BAUD} baud line)\n")
    print(f"{args.rounds} alternating rounds of {args.n} setpoints each; median of the rounds\n")
    print(
        "| way of sending one setpoint | bytes on the line | line limit at 1 Mbaud (Hz) | measured (ms) | rate (Hz) |"
    )
    print("|---|---:|---:|---:|---:|")
    for name in names:
        med = statistics.median(times[name])
        print(f"| {name} | {sizes[name]} | {line_limit_hz(sizes[name]):.0f} | {med * 1e3:.2f} | {1 / med:.0f} |")
    if sdk_reads["failed"]:
        print(
            f"\nThe vendor SDK's sync read timed out in {sdk_reads['failed']} of {sdk_reads['cycles']} cycles;"
            " each was repeated, and its time is in the SDK's row."
        )
    print()
    print("| paced stream (SYNC_WRITE + SYNC_READ each) | setpoints | achieved rate (Hz) | longest setpoint (ms) |")
    print("|---|---:|---:|---:|")
    for rate, rep in streams:
        print(f"| {rate:.0f} Hz asked | {rep.setpoints} | {rep.rate_hz:.1f} | {rep.max_rtt * 1e3:.2f} |")
    print()
    lat = np.array(latencies) * 1e3
    print("| jog key -> goal register | presses | median (ms) | p95 (ms) | max (ms) |")
    print("|---|---:|---:|---:|---:|")
    print(
        f"| JogController.step + FeetechDriver.send_setpoint | {len(lat)} | {np.median(lat):.2f} | "
        f"{np.percentile(lat, 95):.2f} | {lat.max():.2f} |"
    )


if __name__ == "__main__":
    main()
