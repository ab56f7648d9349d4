"""The panel's hot paths, one call at a time: a control period, a page state, a checked target.

The panel's controller (:class:`arm5_pin.panel.PanelController`) drives an SO-101 on the emulated
Feetech bus (six STS3215s) with its control thread not started, so that each call is timed on its
own, in this process:

* ``control period``: :meth:`PanelController._tick` during a slow joint move (the next setpoint,
  the driver's limits, the collision callable, the setpoint written to the bus; no state poll);
* ``control period + poll``: the same with the hardware's state read (the twin sampled, the
  faults checked), as every second period does by default;
* ``page state``: :meth:`PanelController.snapshot` (the torque margins at most every 0.2 s);
* ``checked target``: :meth:`PanelController.check_q` (the driver's limits and the collision
  callable);
* ``page message off the socket``: what the server's reader does with a slider message of the
  controlling page (the heartbeat, the look for an E-STOP, the queue), as for each of 2,000
  queued ones (:class:`arm5_pin.panel.PanelServer`, not started).

The collision callable is a plain function (the cost of the panel's own code, not of a scene).
With ``--before REF`` the same calls are timed on the panel of a git revision too (``git archive
REF`` into a temporary folder, imported first by ``PYTHONPATH``): each side runs in its own
process, the sides alternate round by round; the table gives each side's median over its rounds
of the per-round medians.

    PYTHONPATH=src python benchmarks/bench_panel_tick.py [--calls 1000] [--rounds 4] [--before REF]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import export_revision, so101_params

CASES = ("control period", "control period + poll", "page state", "checked target", "page message off the socket")


def child(calls: int) -> dict[str, float]:
    """Median time of one call of each case (s), in this process."""
    import arm5_pin
    from arm5_pin.hardware.feetech.driver import FeetechDriver
    from arm5_pin.hardware.feetech_sim import FeetechBus
    from arm5_pin.kinematics.model import Arm
    from arm5_pin.panel import PanelController, PanelServer

    params = so101_params()
    bus = FeetechBus(params)
    bus.start()
    driver = FeetechDriver(bus.port, params)
    driver.open()
    c = PanelController(driver, Arm(params), is_free=lambda q: True, heartbeat_timeout=3600.0, status_every=10**9)
    out: dict[str, float] = {"module": str(Path(arm5_pin.__file__).parent)}  # type: ignore[dict-item]
    try:
        c.enable()
        c.set_speed(0.01)
        lo, hi = c.limits.lower, c.limits.upper
        a, b = c.q_cmd.copy(), c.q_cmd.copy()
        a[1], b[1] = max(lo[1], -0.6), min(hi[1], 0.6)

        def timed(fn, n: int) -> float:  # noqa: ANN001
            ts = np.empty(n)
            for k in range(n):
                t0 = time.perf_counter()
                fn(k)
                ts[k] = time.perf_counter() - t0
            return float(np.median(ts))

        goal = [a]

        def tick(k: int, poll: bool = False) -> None:
            if c._motion is None:
                goal[0] = b if goal[0] is a else a
                c.move_joints(goal[0])
            c.heartbeat()
            c._tick(0 if poll else 1)

        c.status_every = 2
        timed(tick, 50)  # warm-up: first setpoints, first plans
        out["control period"] = timed(tick, calls)
        out["control period + poll"] = timed(lambda k: tick(k, poll=True), calls)
        out["page state"] = timed(lambda k: c.snapshot(), calls)
        q = c.q_cmd.copy()
        out["checked target"] = timed(lambda k: c.check_q(q), calls)
        server = PanelServer(c)
        try:
            page = _page(server)
            text = json.dumps({"type": "joint", "index": 1, "value": 0.1})

            def receive(k: int) -> None:
                server._receive(page, text)
                page.queue.clear()

            out["page message off the socket"] = timed(receive, 20 * calls)
        finally:
            server.estop_socket.stop()
            server._sock.close()
    finally:
        c.close()
        driver.close()
        bus.close()
    return out


def _page(server):  # noqa: ANN001, ANN202 - a page of whichever tree is imported
    """A controlling page of ``server`` without a socket (the reader never touches it)."""
    import arm5_pin.panel.server as srv

    page = srv._Client(None)
    server.clients[page.id] = page
    server.controlling = page.id
    return page


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=1000, help="calls per case and round (default 1000)")
    ap.add_argument("--rounds", type=int, default=4, help="rounds per side (default 4)")
    ap.add_argument("--before", metavar="REF", help="also time the panel of this git revision")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.calls)))
        return
    sides: dict[str, str | None] = {"this tree": None}
    tmp = None
    if args.before:
        tmp = tempfile.TemporaryDirectory(prefix="arm5-before-")
        sides = {f"before ({args.before})": str(export_revision(args.before, Path(tmp.name))), "this tree": None}
    got: dict[str, list[dict[str, float]]] = {s: [] for s in sides}
    names = list(sides)
    for r in range(args.rounds):
        for side in names[r % len(names) :] + names[: r % len(names)]:
            env = dict(os.environ)
            if sides[side] is not None:
                env["PYTHONPATH"] = sides[side] + os.pathsep + env.get("PYTHONPATH", "")
            cmd = [sys.executable, __file__, "--child", "--calls", str(args.calls)]
            res = subprocess.run(cmd, env=env, capture_output=True, text=True)
            if res.returncode != 0:
                raise SystemExit(f"{side}: the calls failed:\n{res.stderr[-4000:]}")
            row = json.loads(res.stdout.strip().splitlines()[-1])
            print(f"  round {r + 1}, {side}: {row['module']}", file=sys.stderr)
            got[side].append(row)
    if tmp is not None:
        tmp.cleanup()
    print(
        f"*The panel's hot paths, SO-101 on the emulated bus: median of {args.calls} calls per round, "
        f"{args.rounds} rounds per side alternating; each cell the median of the rounds (min..max) in us*\n"
    )
    print("| case | " + " | ".join(names) + (" | change |" if len(names) > 1 else " |"))
    print("|---|" + "---:|" * (len(names) + (1 if len(names) > 1 else 0)))
    for case in CASES:
        cells, meds = [], []
        for side in names:
            v = np.array([row[case] for row in got[side]]) * 1e6
            meds.append(float(np.median(v)))
            cells.append(f"{np.median(v):.1f} ({v.min():.1f}..{v.max():.1f})")
        change = f" | {100 * (meds[-1] / meds[0] - 1):+.1f} % |" if len(names) > 1 else " |"
        print(f"| {case} | " + " | ".join(cells) + change)


if __name__ == "__main__":
    main()
