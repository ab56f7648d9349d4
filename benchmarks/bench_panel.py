"""Control panel latencies on the emulated board: E-STOP and slider to pulse.

The panel (:class:`arm5_pin.panel.PanelServer`) runs against the real firmware on the emulated
ATmega2560; a websocket client sends what the page sends (``estop``, ``joint``) with the page's
Origin. Each latency is split where the clocks change:

* host: from the message reaching the server to the frame being written to the serial port
  (wall clock; for the E-STOP this includes waiting for the frame in flight, for the slider
  the wait for the next tick of the 50 Hz control loop);
* line: the frame's bytes at the board's baud rate (10 bits per byte);
* board: from the frame's last byte reaching the USART to the pulses being cut (E-STOP: the end
  of every pulse in flight, 0 when none was) or to the first pulse with the new width (slider),
  by the simulated 16 MHz clock (the emulator runs slower than real time; a real Mega2560 sees
  these board times).

STATUS polling is off during the trials so that the frames on the trace are the panel's own.
The panel runs with a scene (default: the paper's, ``Scene.paper()``; ``--scene FILE`` or
``--scene none``), so every target and setpoint goes through the collision check as it does
with ``arm5 panel --scene``.
Goals: E-STOP within one PWM period (20 ms) after the click reaches the server, slider to
pulse within three periods (60 ms).

A second table (``--part queue``) times the E-STOP behind the page's other messages on the
same websocket: from the page's call that sends the E-STOP (so the time is at most what it says)
to the first ESTOP frame written to the serial port (the server's record of it: by the E-STOP
socket's process where that writes it; ``perf_counter`` is one clock for every process), wall
clock, with the panel idle, during a slider drag of 60 messages per second, and right after
2,000 slider messages sent at once (two sliders in turn, so that none replaces the one before
it), and while the panel plans a preview the page asked for just before (an IK target: its IK,
plan and collision checks take about half a second, with single calls into compiled code that
hold the Python interpreter for tens of ms). Goal: within 20 ms with 2,000 messages queued. The
page is a process of its own, as a browser is (it never competes with the panel for the panel's
interpreter). The page's way sends each E-STOP on the E-STOP socket first (a server of its own,
``PanelServer.estop_url``, where the panel has one; ``/estop`` on the page's server before
that), then on the page's socket. With
``--before REF`` the same trials also run on the panel of a git revision (``git archive REF``
into a temporary folder, imported first by ``PYTHONPATH``): each side runs in its own process
(its own emulated board), the sides alternate round by round.

    PYTHONPATH=src python benchmarks/bench_panel.py [--trials 20] [--scene paper|none|FILE]
        [--screenshot docs/images/panel.png] [--part all|board|queue] [--before REF]
        [--rounds 3] [--per-round 3]

``--screenshot`` also saves a picture of the page (headless chromium) with a move previewed
and a refused move's colliding links in red.
"""

from __future__ import annotations

import argparse
import faulthandler
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import export_revision
from websockets.sync.client import connect

from arm5_pin.collision import CollisionChecker, Scene
from arm5_pin.hardware.bridge import ServoBridge
from arm5_pin.hardware.protocol import Command, encode_frame, stream_data
from arm5_pin.kinematics.model import Arm
from arm5_pin.panel import PanelController, PanelError, PanelServer


def wait_idle(seconds: float = 0.3) -> None:
    time.sleep(seconds)


def screenshot(server: PanelServer, path: str) -> None:
    """The page with the arm at a pose, a program and a move previewed (orange ghost)."""
    from playwright.sync_api import sync_playwright

    from arm5_pin.viz import browser_args, find_chromium

    c = server.controller
    c.status_every = 2  # the twin again (the trials ran without STATUS polls)
    c._poll_status()
    if c.status is None or not c.status.enabled:
        c.enable()
    c.heartbeat()
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=find_chromium(), headless=True, args=browser_args())
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.goto(server.url)
        page.wait_for_function("window.panel && window.panel.connected && window.panel.state !== null")
        c.move_joints(np.radians([90, 100, -40, -30, 90]))
        while c._motion is not None:
            time.sleep(0.05)
        page.fill("#program-name", "pick")
        page.click("#teach")
        if c.checker is not None:
            try:  # leaning down onto the table: refused, the colliding links shown in red
                c.move_joints(np.radians([90, 0, -30, 0, 90]))
            except PanelError as exc:
                print(f"refused as expected: {exc}")
        for axis, v in zip("xyz", (60.0, 160.0, 60.0), strict=True):
            page.fill(f"#t{axis}", str(v))
        page.click("#preview")
        page.wait_for_function("!document.getElementById('run-preview').disabled")
        time.sleep(1.5)
        page.screenshot(path=path)
        browser.close()
    print(f"screenshot: {path}\n")


# -- E-STOP behind other messages ---------------------------------------------------------------
SCENARIOS = ("idle", "drag 60/s", "2,000 queued", "planning a preview")
#: The preview's target (m, base frame): its IK, plan and collision checks take about 0.5 s here,
#: with single calls that hold the interpreter for tens of ms.
PREVIEW_TARGET = [0.06, 0.16, 0.06]


class Page:
    """The page's side of the trials in a process of its own, as a browser is: it holds both
    websockets and sends what it is told (one JSON line per order on its stdin, one answer line
    on its stdout), so that nothing it does competes with the panel for the panel's interpreter."""

    def __init__(self, url: str, estop_url: str, origin: str) -> None:
        cmd = [sys.executable, __file__, "--page", url, estop_url, origin]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1)
        self.hello = self.ask({"op": "hello"})

    def ask(self, order: dict) -> dict:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(json.dumps(order) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise SystemExit(f"the page's process ended (exit {self.proc.wait()})")
        return json.loads(line)

    def send(self, *msgs: dict) -> None:
        self.ask({"op": "send", "msgs": list(msgs)})

    def close(self) -> None:
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        self.proc.wait(timeout=60)


def page_main(url: str, estop_url: str, origin: str) -> None:
    """The page's process (see :class:`Page`)."""
    with connect(url, origin=origin, open_timeout=60, max_queue=None) as ws:
        stop_ws = connect(estop_url, origin=origin, open_timeout=60)
        hello = json.loads(ws.recv(timeout=60))
        for line in sys.stdin:
            order = json.loads(line)
            answer: dict = {}
            op = order["op"]
            if op == "hello":
                answer = {"client": hello["client"]}
            elif op == "send":
                for msg in order["msgs"]:
                    ws.send(json.dumps(msg))
            elif op == "drag":  # joint1 dragged back and forth, one message per 1/60 s
                t_next = time.perf_counter()
                for i in range(order["n"]):
                    ws.send(
                        json.dumps({"type": "joint", "index": 0, "value": float(np.radians(90 - 20 * np.sin(i / 15)))})
                    )
                    t_next += 1 / 60
                    time.sleep(max(0.0, t_next - time.perf_counter()))
            elif op == "queue":  # two sliders in turn, so that none replaces the one before it
                for i in range(order["n"]):
                    value = float(np.radians(90 + 10 * ((i // 2) % 2)))
                    ws.send(json.dumps({"type": "joint", "index": i % 2, "value": value}))
            elif op == "estop":
                if "preview" in order:  # the E-STOP while the panel plans a preview
                    ws.send(json.dumps({"type": "preview", "position": order["preview"]}))
                    time.sleep(order["delay"])
                answer["t_sent"] = time.perf_counter()  # before the send: the latency is at most what it says
                if order["channel"] == "/estop":
                    stop_ws.send(json.dumps({"type": "estop", "client": hello["client"]}))
                    answer["t_arrived"] = time.perf_counter()  # the first E-STOP's bytes are at the server
                ws.send(json.dumps({"type": "estop"}))
                answer.setdefault("t_arrived", time.perf_counter())
            print(json.dumps(answer), flush=True)
        stop_ws.close()


def queue_trials(per_round: int, scene_arg: str) -> list[dict]:
    """``per_round`` trials of each scenario on a fresh panel (this process's ``arm5_pin``); the
    page in a process of its own."""
    bridge = ServoBridge("sim", timeout=5.0)
    scene = None if scene_arg == "none" else Scene.paper() if scene_arg == "paper" else Scene.from_file(scene_arg)
    checker = None if scene is None else CollisionChecker(Arm(bridge.params), scene)
    controller = PanelController(bridge, checker=checker, heartbeat_timeout=5.0)
    server = PanelServer(controller, scene=scene)
    server.start()
    rows: list[dict] = []
    page = None
    try:
        url = server.url.replace("http://", "ws://").replace("/?", "/ws?")
        origin = f"http://127.0.0.1:{server.port}"
        # the page's way where the panel has it: the E-STOP on /estop first, then on its own socket
        channels = ["/ws", "/estop"] if hasattr(server, "estops") else ["/ws"]
        # the E-STOP socket: a server of its own where the panel has one (estop_url), else /estop
        estop_url = getattr(server, "estop_url", url.replace("/ws?", "/estop?"))
        page = Page(url, estop_url, origin)

        def drained(k: int) -> None:
            """Every message sent so far has been handled (the speed sentinel is in place)."""
            value = 0.3 + 0.01 * (k % 7)
            page.send({"type": "speed", "value": value})
            while abs(controller.speed - value) > 1e-12:
                page.send({"type": "heartbeat"})
                time.sleep(0.02)

        k = 0
        cases = [(name, ch) for name in SCENARIOS for ch in channels]
        for trial in range(per_round):
            faulthandler.dump_traceback_later(600, exit=True)  # a stuck trial shows where, then ends
            r = trial % len(cases)
            for name, channel in cases[r:] + cases[:r]:  # rotating order
                k += 1
                controller.enable()
                controller.move_joints(np.radians([90, 90, 0, 0, 90]))
                while controller._motion is not None:
                    page.send({"type": "heartbeat"})
                    time.sleep(0.02)
                drained(k)
                prev = controller.last_estop.get("written", 0.0)
                if name == "drag 60/s":
                    page.ask({"op": "drag", "n": 30 + 7 * (trial % 5)})
                elif name == "2,000 queued":
                    page.ask({"op": "queue", "n": 2000})
                elif name == "idle":
                    time.sleep(0.3)
                order = {"op": "estop", "channel": channel}
                if name == "planning a preview":  # the E-STOP at another moment of the planning each trial
                    order.update(preview=PREVIEW_TARGET, delay=0.05 + 0.035 * ((3 * trial + k) % 10))
                times = page.ask(order)
                t_sent = times["t_sent"]
                if hasattr(server, "estops"):  # the server's own record of each E-STOP
                    while not (seen := [e for e in list(server.estops) if e["received"] >= t_sent]):
                        time.sleep(0.0005)
                    written = min(e["written"] for e in seen)  # the first ESTOP frame on the port
                else:
                    while controller.last_estop.get("written", 0.0) == prev:
                        time.sleep(0.0005)
                    seen, written = [], controller.last_estop["written"]
                row = {"scenario": name, "channel": channel, "latency_s": written - t_sent}
                row["arrived_s"] = written - times["t_arrived"]
                drained(k + 1000)
                first = [e for e in seen if e["written"] == written]
                reports = [r for r in getattr(server.estop_socket, "reports", []) if r.get("written") == written]
                if reports:  # the E-STOP process's own times: taken off the socket, write begun, written
                    row["write_s"] = reports[0]["written"] - reports[0]["write"]
                    row["tries"] = reports[0]["tries"]
                if first:  # the server's own record of that E-STOP, where it keeps one
                    row["server_s"] = first[0]["written"] - first[0]["received"]
                rows.append(row)
        faulthandler.cancel_dump_traceback_later()
    finally:
        if page is not None:
            page.close()
        server.stop()
        bridge.close()
    return rows


def queue_part(args: argparse.Namespace) -> None:
    """Rounds of child processes, one per side, alternating; then the table."""
    sides: dict[str, str | None] = {"this tree": None}
    tmp = None
    if args.before:
        tmp = tempfile.TemporaryDirectory(prefix="arm5-before-")
        sides = {f"before ({args.before})": str(export_revision(args.before, Path(tmp.name))), "this tree": None}
    results: dict[str, list[dict]] = {side: [] for side in sides}
    names = list(sides)
    for r in range(args.rounds):
        for side in names[r % len(names) :] + names[: r % len(names)]:
            env = dict(os.environ)
            if sides[side] is not None:
                env["PYTHONPATH"] = sides[side] + os.pathsep + env.get("PYTHONPATH", "")
            cmd = [sys.executable, __file__, "--child", str(args.per_round), "--scene", args.scene]
            out = subprocess.run(cmd, env=env, capture_output=True, text=True)
            if out.returncode != 0:
                raise SystemExit(f"{side}: the trials failed:\n{out.stderr[-4000:]}")
            child = json.loads(out.stdout.strip().splitlines()[-1])
            print(f"  round {r + 1}, {side}: {child['module']}", file=sys.stderr)
            results[side] += child["rows"]
    if tmp is not None:
        tmp.cleanup()
    n = sum(len(v) for v in results.values())
    print(f"## E-STOP behind the page's other messages ({n} trials, scene: {args.scene})\n")
    print("To the first ESTOP frame written to the port (wall clock, ms), from the page's call that sends the")
    print("E-STOP (the page: a process of its own; at most what it takes) and from that call's return (the bytes")
    print("are in the server's socket on the loopback; at least what it takes, as the page may wait for a core")
    print("before it reads the clock); the server's part: the message taken off the socket -> that frame; of")
    print("it, the write itself (where the E-STOP process writes the frame; writes: how many it took).\n")
    print(
        "| panel | E-STOP sent on | case | trials | from the call: median | p95 | max | from its return: max "
        "| server part, max | the write, max | writes, max |"
    )
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for side, channel, name in [(sd, ch, nm) for sd in names for ch in ("/ws", "/estop") for nm in SCENARIOS]:
        rows = [r for r in results[side] if r["scenario"] == name and r.get("channel", "/ws") == channel]
        if rows:
            lat = np.array([r["latency_s"] for r in rows]) * 1e3
            arrived = max(r["arrived_s"] for r in rows) * 1e3
            srv = [r["server_s"] * 1e3 for r in rows if "server_s" in r]
            part = f"{max(srv):.2f}" if srv else "-"
            wr = [r["write_s"] * 1e3 for r in rows if "write_s" in r]
            write = f"{max(wr):.2f} | {max(r['tries'] for r in rows if 'tries' in r)}" if wr else "- | -"
            where = "the page's socket" if channel == "/ws" else "E-STOP socket, then the page's socket"
            print(
                f"| {side} | {where} | {name} | {len(rows)} | {np.median(lat):.2f} | {np.percentile(lat, 95):.2f} "
                f"| {lat.max():.2f} | {arrived:.2f} | {part} | {write} |"
            )
    mine = [r for r in results["this tree"] if r["scenario"] == "2,000 queued" and r.get("channel") == "/estop"]
    hi = max(r["latency_s"] for r in mine) * 1e3
    lo = max(r["arrived_s"] for r in mine) * 1e3
    met = "met" if hi <= 20 else "NOT met" if lo > 20 else "met from the bytes at the server, not from the call"
    print(f"\nGoal: within 20 ms with 2,000 queued, the page's way (max): {met} ({lo:.2f} .. {hi:.2f} ms).\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20, help="trials per latency (default 20)")
    ap.add_argument("--screenshot", metavar="PNG", help="also save a screenshot of the page here")
    ap.add_argument("--scene", default="paper", help="'paper' (default), 'none' or a scene file (TOML)")
    ap.add_argument("--part", choices=("all", "board", "queue"), default="all", help="which tables (default all)")
    ap.add_argument("--before", metavar="REF", help="also time the E-STOP queue cases on this git revision")
    ap.add_argument("--rounds", type=int, default=3, help="queue part: rounds per side (default 3)")
    ap.add_argument("--per-round", type=int, default=3, help="queue part: trials per case and round (default 3)")
    ap.add_argument("--child", type=int, metavar="N", help=argparse.SUPPRESS)
    ap.add_argument("--page", nargs=3, metavar=("URL", "ESTOP_URL", "ORIGIN"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.page is not None:
        page_main(*args.page)
        return
    if args.child is not None:
        import arm5_pin

        rows = queue_trials(args.child, args.scene)
        print(json.dumps({"module": str(Path(arm5_pin.__file__).parent), "rows": rows}))
        return
    if args.part in ("all", "board"):
        board_part(args)
    if args.part in ("all", "queue"):
        queue_part(args)


def board_part(args: argparse.Namespace) -> None:
    """E-STOP and slider from the message at the server to the pulses (the first table)."""

    bridge = ServoBridge("sim", timeout=1.0)
    board = bridge.board
    scene = None if args.scene == "none" else Scene.paper() if args.scene == "paper" else Scene.from_file(args.scene)
    checker = None if scene is None else CollisionChecker(Arm(bridge.params), scene)
    controller = PanelController(bridge, checker=checker, status_every=10**9, heartbeat_timeout=5.0)
    server = PanelServer(controller, scene=scene)
    server.start()
    baud = bridge.info.baud
    pin0 = bridge.params.joints[0].servo.pin
    n = bridge.servo.n_joints
    estop_line = len(encode_frame(0, Command.ESTOP)) * 10 / baud
    stream_line = len(encode_frame(0, Command.STREAM, stream_data(0, 20, [3000] * n))) * 10 / baud
    origin = f"http://127.0.0.1:{server.port}"
    ws_url = server.url.replace("http://", "ws://").replace("/?", "/ws?")
    rows_e, rows_s = [], []
    try:
        with connect(ws_url, origin=origin, open_timeout=10) as ws:
            ws.recv(timeout=10)  # hello

            def send(msg: dict) -> None:
                ws.send(json.dumps(msg))

            def drain() -> None:
                try:
                    while True:
                        ws.recv(timeout=0)
                except TimeoutError:
                    pass

            for trial in range(args.trials):
                # -- slider: joint1 to a new angle from rest -------------------------------
                controller._poll_status()
                if controller.status is None or not controller.status.enabled:
                    controller.enable()
                # rest (pulses on) at a pose other than the commanded one, so that a move happens
                controller.move_joints(np.radians([90, 90, 0, 0, 90 + (5 if trial % 2 else -5)]))
                while controller._motion is not None:
                    send({"type": "heartbeat"})
                    time.sleep(0.05)
                wait_idle()
                drain()
                n0 = len(board.pulses().delimiters)
                target = np.radians(90 + (20 if trial % 2 else -20))
                before_start = controller.last_motion_start.get("sent", 0.0)
                send({"type": "joint", "index": 0, "value": float(target)})
                while controller.last_motion_start.get("sent", 0.0) == before_start:
                    time.sleep(0.002)
                t_recv = server.last_receipt  # no other message was sent since
                host_from_receipt = controller.last_motion_start["sent"] - t_recv
                while controller._motion is not None:
                    time.sleep(0.05)
                wait_idle(0.2)
                tr = board.pulses()
                d1 = tr.delimiters[n0]
                rise, width = tr.on(pin0)
                before = width[rise < d1][-1]
                later = (rise > d1) & (np.abs(width - before) > 0.25)
                board_s = float(rise[later][0] - d1)
                rows_s.append((host_from_receipt, stream_line, board_s))

                # -- E-STOP while joint1 moves ------------------------------------------------
                controller.set_speed(0.1)
                send({"type": "joint", "index": 0, "value": float(np.radians(90))})
                time.sleep(0.25 + 0.02 * (trial % 5))  # a different phase of the PWM period each trial
                prev = controller.last_estop.get("entered", 0.0)
                send({"type": "estop"})
                while controller.last_estop.get("entered", 0.0) == prev:
                    time.sleep(0.005)
                time.sleep(0.1)
                e = controller.last_estop
                host_e = e["written"] - server.last_receipt
                wait_idle(0.3)
                tr = board.pulses()
                d_estop = tr.delimiters[-3]  # the immediate ESTOP frame, the bridge's ESTOP, a STATUS
                cut = 0.0  # pins low when nothing was high after the frame arrived
                for j in range(n):
                    r, w = tr.on(bridge.params.joints[j].servo.pin)
                    end = r + w * 1e-6
                    high = end > d_estop  # a pulse in flight (or one begun before the frame was read)
                    if high.any():
                        cut = max(cut, float(end[high].max() - d_estop))
                rows_e.append((host_e, estop_line, cut))
                controller.set_speed(0.3)
                controller.enable()
        if args.screenshot:
            screenshot(server, args.screenshot)
    finally:
        server.stop()
        bridge.close()

    def table(title: str, rows: list, goal: float) -> None:
        a = np.array(rows, dtype=float) * 1e3
        total = a.sum(axis=1)
        print(f"### {title} ({len(rows)} trials, ms)\n")
        print("| part | median | p95 | max |")
        print("|---|---:|---:|---:|")
        for k, name in enumerate(["host (wall clock)", "line (bytes at baud)", "board (simulated clock)"]):
            print(f"| {name} | {np.median(a[:, k]):.2f} | {np.percentile(a[:, k], 95):.2f} | {a[:, k].max():.2f} |")
        print(
            f"| **total** | **{np.median(total):.2f}** | **{np.percentile(total, 95):.2f}** | **{total.max():.2f}** |"
        )
        met = total.max() <= goal
        print(
            f"\nGoal: within {goal:.0f} ms after the message reaches the server: {'met' if met else 'NOT met'} (max).\n"
        )

    inflight = sum(1 for r in rows_e if r[2] > 0)
    print(f"## Control panel latencies on the emulated board ({baud} baud, scene: {args.scene})\n")
    table("E-STOP: message at the server -> pulses cut", rows_e, 20.0)
    print(
        f"A pulse was in flight (and was cut short) at {inflight} of {len(rows_e)} E-STOPs; otherwise the pins\n"
        "were already low and no pulse followed.\n"
    )
    table("Slider: message at the server -> first pulse of the new width", rows_s, 60.0)


if __name__ == "__main__":
    main()
