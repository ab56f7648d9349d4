"""``arm5 panel``: the control panel in the browser."""

from __future__ import annotations

import argparse
import sys

from ._common import load_params


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("panel", help="serve the control panel (3-D view, sliders, jog, E-STOP) on 127.0.0.1")
    p.add_argument(
        "--port", required=True, help="serial port (e.g. /dev/ttyACM0), or 'sim' for the emulated board (or bus)"
    )
    p.add_argument(
        "--arm", "--params", dest="params", metavar="FILE", help="arm description (TOML); default: the paper's arm"
    )
    p.add_argument("--scene", metavar="FILE", help="scene file (TOML): drawn, and every motion is checked against it")
    p.add_argument(
        "--programs", metavar="DIR", help="folder of program files (TOML): loaded at the start, the page saves there"
    )
    p.add_argument("--http-port", type=int, default=0, metavar="N", help="web port on 127.0.0.1 (default: a free one)")
    p.add_argument(
        "--timeout", type=float, default=0.0, metavar="S", help="stop after S seconds (default: until Ctrl-C)"
    )
    p.set_defaults(func=cmd_panel)


def cmd_panel(args: argparse.Namespace) -> int:
    from ..hardware.drivers import open_driver
    from ..kinematics.model import Arm
    from ..panel import PanelController, PanelServer

    params = load_params(args)
    if args.timeout < 0:
        raise ValueError(f"--timeout: must be >= 0 s, got {args.timeout}")
    arm = Arm(params)
    scene = checker = None
    if args.scene:
        from ..collision import CollisionChecker, Scene

        scene = Scene.from_file(args.scene)
        checker = CollisionChecker(arm, scene)
    if args.port == "sim":
        print("starting the emulated board ...", file=sys.stderr, flush=True)
    bridge = open_driver(params, args.port)  # the bus driver for a bus arm, else the Mega2560 bridge
    try:
        bridge.open()
        controller = PanelController(bridge, arm, checker=checker)
        server = PanelServer(controller, port=args.http_port, scene=scene, programs_dir=args.programs)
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
