"""The ``arm5`` command line.

Each command group lives in its own module in this package with a ``register(subparsers)``
function; :data:`COMMAND_MODULES` lists them in the order ``arm5 --help`` shows them. A
command's handler takes the parsed arguments and returns the exit code. Errors on bad input
(:class:`ValueError`, which every input error of the library derives from, and
:class:`~arm5_pin.exceptions.Arm5Error`) print one line and exit with code 2.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from ..exceptions import Arm5Error

#: Modules of this package that add commands, in help order.
COMMAND_MODULES = ("kinematics", "dh", "ik", "plan", "view", "hardware", "paper", "demo")


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line (and exit code 2, as argparse's)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The full ``arm5`` parser with every command registered."""
    parser = _Parser(prog="arm5", description="A 5-DOF servo arm from its DH table to moving hardware.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress and details")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``arm5`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    try:
        return int(args.func(args) or 0)
    except (Arm5Error, ValueError, OSError) as exc:
        print(f"arm5 {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"arm5 {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
