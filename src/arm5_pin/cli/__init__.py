"""The ``arm5`` command line.

Each command group lives in its own module in this package with a ``register(subparsers)``
function; :data:`COMMAND_MODULES` lists them in the order ``arm5 --help`` shows them. A
command's handler takes the parsed arguments and returns the exit code. Errors on bad input
(:class:`ValueError`, which every input error of the library derives from, and
:class:`~arm5_pin.exceptions.Arm5Error`) and file-system errors print one line, in words, and
exit with code 2. A closed output pipe (``arm5 ... | head``) ends the command quietly, with the
exit code of a process killed by SIGPIPE (141), as Unix tools do.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import signal
import sys
from collections.abc import Sequence

from ..exceptions import Arm5Error
from ._common import describe_os_error

#: Options and arguments that name a file or folder: an empty value is an error, not "unset".
PATH_ARGUMENTS = {
    "params": "--params",
    "out": "--out",
    "output": "--output",
    "png": "--png",
    "vcd": "--vcd",
    "csv": "CSV",
    "file": "FILE.csv",
    "scene": "--scene",
    "init_file": "FILE.toml",
}

#: Exit code of a process ended by SIGPIPE, as a shell reports it.
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE

#: Modules of this package that add commands, in help order.
COMMAND_MODULES = (
    "arm",
    "kinematics",
    "dh",
    "ik",
    "dynamics",
    "plan",
    "collision",
    "view",
    "hardware",
    "hands_on",
    "bus",
    "panel",
    "paper",
    "demo",
)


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
    _refuse_empty_paths(args)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at exit
        return code
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except (Arm5Error, ValueError) as exc:
        return _error(args, str(exc))
    except OSError as exc:
        return _error(args, describe_os_error(exc))
    except KeyboardInterrupt:
        print(f"arm5 {args.command}: interrupted", file=sys.stderr)
        return 130


def _error(args: argparse.Namespace, message: str) -> int:
    print(f"arm5 {args.command}: error: {message}", file=sys.stderr)
    return 2


def _refuse_empty_paths(args: argparse.Namespace) -> None:
    """``--params ""`` and friends: a usage error, where argparse would hand on an empty name."""
    for dest, flag in PATH_ARGUMENTS.items():
        value = getattr(args, dest, None)
        if isinstance(value, str) and not value.strip():
            print(
                f"arm5 {args.command}: error: {flag}: an empty file name; give a path or leave the option out",
                file=sys.stderr,
            )
            raise SystemExit(2)


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's last flush does not fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # pragma: no cover - stdout without a file descriptor
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
