"""Emulated Feetech bus benchmark: sync-write + sync-read rounds per second for 6 STS3215s.

One round is what a driver does per setpoint: a SYNC_WRITE of the six goal positions (2 bytes
each, no answer) and a SYNC_READ of the six servos' feedback (``--read`` bytes from address 56:
position, speed, load, voltage, temperature at the default 8), answered by six status packets.
Measured in one run, peers side by side in rotating order (``--reps`` rounds of ``--n`` each):

- clients: the vendor SDK (``scservo_sdk``: ``GroupSyncWrite.txPacket`` + ``GroupSyncRead.txRxPacket``)
  and a bare pyserial client (prebuilt packets, one blocking read of the answer's length);
- where the bus runs: a thread of the benchmark's process (``FeetechBus``, sharing the GIL
  with the client), or its own process (``arm5 sim --bus feetech --arm so100.urdf``);
- the emulator alone: ``FeetechBus.feed`` called directly (no pty, no client): its ceiling.

Beside them, the 1 Mbaud line limit of the same round: (bytes of the three kinds of packets)
x 10 bits / 1e6 baud, with the servos' return delay 0 (what LeRobot configures) and at the
factory 250 (500 us before each answer). A real bus cannot beat that line; the driver's
>= 100 Hz goal needs the emulator (and the client) well above it to measure the driver, not them.

    python benchmarks/bench_bus_sim.py [--n 300] [--reps 3] [--read 8]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import sysconfig
import time
from collections.abc import Callable
from pathlib import Path

import scservo_sdk as scs
import serial

from arm5_pin.hardware.feetech_sim import FeetechBus
from arm5_pin.hardware.feetech_sim.packets import BROADCAST_ID, Instruction, instruction_packet

N_SERVOS = 6
GOAL, FEEDBACK = 42, 56
SO100 = (
    Path(sysconfig.get_paths()["purelib"])
    / "cmeel.prefix/share/example-robot-data/robots/so_arm_description/urdf/so100.urdf"
)


def packets(read: int) -> tuple[bytes, bytes, int]:
    """(sync write, sync read, answer length) of one round."""
    params = bytearray([GOAL, 2])
    for i in range(1, N_SERVOS + 1):
        params += bytes([i, 0x00, 0x08])
    sw = instruction_packet(BROADCAST_ID, Instruction.SYNC_WRITE, bytes(params))
    sr = instruction_packet(BROADCAST_ID, Instruction.SYNC_READ, bytes([FEEDBACK, read, *range(1, N_SERVOS + 1)]))
    return sw, sr, N_SERVOS * (6 + read)


def sdk_round(port: str, read: int) -> tuple[Callable[[], None], Callable[[], None]]:
    ph = scs.PortHandler(port)
    assert ph.openPort() and ph.setBaudRate(1_000_000)
    pk = scs.PacketHandler(0)
    writer = scs.GroupSyncWrite(ph, pk, GOAL, 2)
    reader = scs.GroupSyncRead(ph, pk, FEEDBACK, read)
    for i in range(1, N_SERVOS + 1):
        writer.addParam(i, [0x00, 0x08])
        reader.addParam(i)

    def one() -> None:
        assert writer.txPacket() == scs.COMM_SUCCESS
        result = reader.txRxPacket()
        assert result == scs.COMM_SUCCESS, pk.getTxRxResult(result)

    return one, ph.closePort


def raw_round(port: str, read: int) -> tuple[Callable[[], None], Callable[[], None]]:
    ser = serial.Serial(port, 1_000_000, timeout=2.0)
    sw, sr, answer = packets(read)
    out = sw + sr

    def one() -> None:
        ser.write(out)
        got = ser.read(answer)
        assert len(got) == answer, f"{len(got)} of {answer} bytes"

    return one, ser.close


def direct_round(bus: FeetechBus, read: int) -> tuple[Callable[[], None], Callable[[], None]]:
    sw, sr, answer = packets(read)

    def one() -> None:
        assert len(bus.feed(sw)) == 0 and len(bus.feed(sr)) == answer

    return one, lambda: None


def measure(one: Callable[[], None], n: int) -> list[float]:
    times = []
    for _ in range(n):
        t = time.perf_counter()
        one()
        times.append(time.perf_counter() - t)
    return times


def start_process_bus() -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "arm5_pin.cli", "sim", "--bus", "feetech", "--arm", str(SO100), "--seconds", "600"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    assert proc.stdout is not None
    return proc, proc.stdout.readline().strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300, help="rounds per measurement (default 300)")
    ap.add_argument("--reps", type=int, default=3, help="measurements per peer, in rotating order (default 3)")
    ap.add_argument("--read", type=int, default=8, help="feedback bytes read per servo from address 56 (default 8)")
    args = ap.parse_args()

    sw, sr, answer = packets(args.read)
    line_bytes = len(sw) + len(sr) + answer
    line_s = line_bytes * 10 / 1e6

    thread_bus = FeetechBus(N_SERVOS)
    thread_bus.start()
    direct_bus = FeetechBus(N_SERVOS)
    proc, proc_port = start_process_bus()
    peers: dict[str, tuple[Callable[[], None], Callable[[], None]]] = {
        "SDK, bus in a thread": sdk_round(thread_bus.port, args.read),
        "pyserial, bus in a thread": raw_round(thread_bus.port, args.read),
        "SDK, bus in its own process": sdk_round(proc_port, args.read),
        "pyserial, bus in its own process": raw_round(proc_port, args.read),
        "emulator alone (FeetechBus.feed)": direct_round(direct_bus, args.read),
    }
    results: dict[str, list[float]] = {name: [] for name in peers}
    try:
        for one, _ in peers.values():
            measure(one, 20)  # warm up
        names = list(peers)
        for rep in range(args.reps):
            order = names[rep % len(names) :] + names[: rep % len(names)]
            for name in order:
                results[name] += measure(peers[name][0], args.n)
                print(f"  rep {rep + 1}: {name} done", file=sys.stderr)
    finally:
        for _, close in peers.values():
            close()
        thread_bus.close()
        proc.terminate()
        proc.wait(timeout=30)

    print(
        f"\nSync-write (goal, 2 B) + sync-read (feedback, {args.read} B) rounds, {N_SERVOS} servos, "
        f"{args.reps} x {args.n} rounds per peer, rotating order"
    )
    print("(rounds/s: rounds over the time they took; median and p95: of one round)")
    print(f"{'peer':40} {'rounds/s':>9} {'median ms':>10} {'p95 ms':>8}")
    for name, times in results.items():
        rate = len(times) / sum(times)
        times.sort()
        median = statistics.median(times)
        p95 = times[int(0.95 * (len(times) - 1))]
        print(f"{name:40} {rate:9.0f} {median * 1e3:10.3f} {p95 * 1e3:8.3f}")
    print(f"{'1 Mbaud line, return delay 0':40} {1 / line_s:9.0f} {line_s * 1e3:10.3f} {line_s * 1e3:8.3f}")
    delayed = line_s + N_SERVOS * 500e-6
    label = "1 Mbaud line, return delay 250 (500 us)"
    print(f"{label:40} {1 / delayed:9.0f} {delayed * 1e3:10.3f} {delayed * 1e3:8.3f}")
    print(f"(line: {len(sw)} + {len(sr)} + {answer} = {line_bytes} bytes per round at 10 bits per byte)")


if __name__ == "__main__":
    main()
