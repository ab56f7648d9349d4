"""``arm5 panel``: the control panel in the browser."""

from __future__ import annotations

import argparse
import sys

from ._common import load_params


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("panel", help="serve the control panel (3-D view, sliders, jog, E-STOP) on 127.0.0.1")
    p.add_argument("--port", required=True, help="serial port (e.g. /dev/ttyACM0), or 'sim' for the emulated board")
    p.add_argument(
        "--arm", "--params", dest="params", metavar="FILE", help="arm description (TOML); default: the paper's arm"
    )
    p.add_argument("--scene", metavar="FILE", help="scene file (TOML) for collision checks and drawing")
    p.add_argument("--http-port", type=int, default=0, metavar="N", help="web port on 127.0.0.1 (default: a free one)")
    p.add_argument(
        "--timeout", type=float, default=0.0, metavar="S", help="stop after S seconds (default: until Ctrl-C)"
    )
    p.set_defaults(func=cmd_panel)


def _scene_checker(path: str, arm):  # pragma: no cover - needs the collision package
    try:
        from ..collision import CollisionChecker, Scene
    except ImportError as exc:
        raise ValueError(f"--scene: this installation has no collision package ({exc})") from exc
    scene = Scene.from_file(path)
    checker = CollisionChecker(arm, scene=scene)
    return scene, (lambda q: not checker.in_collision(q))


def cmd_panel(args: argparse.Namespace) -> int:
    from ..hardware.bridge import ServoBridge
    from ..kinematics.model import Arm
    from ..panel import PanelController, PanelServer

    params = load_params(args)
    if args.timeout < 0:
        raise ValueError(f"--timeout: must be >= 0 s, got {args.timeout}")
    arm = Arm(params)
    scene, is_free = (None, None)
    if args.scene:
        scene, is_free = _scene_checker(args.scene, arm)
    if args.port == "sim":
        print("starting the emulated board ...", file=sys.stderr, flush=True)
    bridge = ServoBridge(args.port, params)
    try:
        controller = PanelController(bridge, arm, is_free=is_free)
        server = PanelServer(controller, port=args.http_port, scene=scene)
        url = server.start()
        print(url, flush=True)
        print(
            "open the URL above in a browser on this machine; E-STOP: the red button, space or escape "
            "(Ctrl-C stops the panel, the arm holds its pose)",
            file=sys.stderr,
            flush=True,
        )
        try:
            server.wait(args.timeout or None)
        finally:
            server.stop()
    finally:
        bridge.close()
    return 0
