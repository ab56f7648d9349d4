"""Serial link benchmark on the emulated board: status round trip and ACKed setpoint streaming.

Measures, in one run on the emulated ATmega2560 (the real firmware behind a pty):

- the round-trip time of a STATUS request,
- the sustained rate of STREAM setpoints sent back to back, each waiting for its ACK,

both by the board's own clock (``uptime_us`` in STATUS) and by the wall clock, against the
physical limit of the line: (request bytes + reply bytes) x 10 bits / baud. The emulator runs
slower than the real chip here, so its speed relative to real time (board seconds per wall
second) is printed from the same run; times by the board clock are what a real Mega2560
would see if the host answered as fast as it does here.

    PYTHONPATH=src python benchmarks/bench_serial.py [--n 300]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from arm5_pin.hardware.bridge import ServoBridge
from arm5_pin.hardware.protocol import Command, encode_frame, status_length, stream_data


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300, help="requests per measurement (default 300)")
    args = ap.parse_args()

    with ServoBridge("sim", timeout=2.0) as arm:
        baud = arm.info.baud
        arm.enable()
        q0 = np.radians([90, 90, 0, 0, 90])
        arm.move_to(q0, 0.0)
        for _ in range(20):  # warm up
            arm.status()

        # STATUS round trip
        s0, w0 = arm.status(), time.perf_counter()
        for _ in range(args.n):
            arm.status()
        w1, s1 = time.perf_counter(), arm.status()
        status_board = ((s1.uptime_us - s0.uptime_us) % 2**32) / 1e6 / (args.n + 1)
        status_wall = (w1 - w0) / args.n
        status_bytes = len(encode_frame(0, Command.STATUS)) + len(
            encode_frame(0, Command.STATUS | 0x80, bytes(status_length(arm.info.n_joints)))
        )
        speed_a = ((s1.uptime_us - s0.uptime_us) % 2**32) / 1e6 / (w1 - w0)

        # ACKed setpoint stream, back to back
        ticks = [int(t) for t in arm.servo.ticks(q0)]
        s2, w2 = arm.status(), time.perf_counter()
        for k in range(args.n):
            arm.request(Command.STREAM, stream_data((s2.stream_index + 1 + k) & 0xFFFF, 10, ticks))
        w3, s3 = time.perf_counter(), arm.status()
        arm.stop()
        stream_board = ((s3.uptime_us - s2.uptime_us) % 2**32) / 1e6 / (args.n + 1)
        stream_wall = (w3 - w2) / args.n
        stream_bytes = len(encode_frame(0, Command.STREAM, stream_data(0, 10, ticks))) + len(
            encode_frame(0, Command.STREAM | 0x80, b"\x02")
        )
        speed_b = ((s3.uptime_us - s2.uptime_us) % 2**32) / 1e6 / (w3 - w2)
        lost = (s3.stream_setpoints - s2.stream_setpoints) - args.n
        gaps = s3.stream_gaps - s2.stream_gaps

    def limit(nbytes: int) -> float:
        return nbytes * 10 / baud

    rows = [
        ("STATUS round trip", status_bytes, status_board, status_wall),
        ("STREAM setpoint + ACK", stream_bytes, stream_board, stream_wall),
    ]
    print(f"## Serial link on the emulated board ({baud} baud, {args.n} requests each)\n")
    print(
        "| exchange | bytes (req+reply) | line limit (ms) | board clock (ms) | ratio to limit "
        "| rate, board clock (Hz) | wall clock (ms) | rate, wall clock (Hz) |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, nbytes, board, wall in rows:
        lim = limit(nbytes)
        print(
            f"| {name} | {nbytes} | {lim * 1e3:.2f} | {board * 1e3:.2f} | {board / lim:.2f}x "
            f"| {1 / board:.0f} | {wall * 1e3:.2f} | {1 / wall:.0f} |"
        )
    print()
    print(
        f"Emulator speed (board s per wall s): {speed_a:.2f} during the STATUS run, "
        f"{speed_b:.2f} during the stream run."
    )
    print(f"Stream check: {lost} setpoints lost or duplicated, {gaps} index gaps (board counters).")
    goal_rate = 1 / stream_board >= 100
    goal_limit = stream_board / limit(stream_bytes) <= 2.0
    print(
        f"Goal (board clock): ACKed streaming >= 100 Hz: {'met' if goal_rate else 'NOT met'}; "
        f"within 2x of the line limit: {'met' if goal_limit else 'NOT met'}."
    )


if __name__ == "__main__":
    main()
