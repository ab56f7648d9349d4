"""Helpers shared by the command modules: joint-value arguments, the arm, JSON output."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np

from ..description.params import ArmParams
from ..kinematics.model import Arm


def add_params_argument(parser: argparse.ArgumentParser) -> None:
    """``--arm FILE`` (alias ``--params FILE``): an arm description other than the packaged default.

    The file is a TOML description (DH rows or a ``[urdf]`` section) or a URDF; the value lands
    in ``args.params``.
    """
    parser.add_argument(
        "--arm",
        "--params",
        dest="params",
        metavar="FILE",
        help="the arm: a description (TOML: DH rows or [urdf]) or a URDF file; default: the paper's arm "
        "(--params is the same option)",
    )


def add_joint_arguments(parser: argparse.ArgumentParser, name: str = "q", optional: bool = False) -> None:
    """Positional joint values and ``--deg``."""
    parser.add_argument(
        name,
        nargs="*" if optional else "+",
        type=float,
        metavar="Q",
        help="joint values, one per joint (rad, or degrees with --deg)",
    )
    if not any(a.dest == "deg" for a in parser._actions):
        parser.add_argument("--deg", action="store_true", help="joint values are in degrees")


def load_params(args: argparse.Namespace) -> ArmParams:
    """The description named by ``--arm`` (TOML or URDF), or the default."""
    path = getattr(args, "params", None)
    return ArmParams.load(path) if path else ArmParams.default()


def load_arm(args: argparse.Namespace) -> Arm:
    """The :class:`Arm` for ``--arm``."""
    return Arm(load_params(args))


def joint_values(values: list[float], arm: Arm, deg: bool, field: str = "q") -> np.ndarray:
    """Joint values from the command line in rad, checked for count and finiteness."""
    if len(values) != arm.nq:
        raise ValueError(f"{field}: expected {arm.nq} joint values, got {len(values)}")
    q = np.array(values, dtype=float)
    if deg:
        q = np.radians(q)
    return arm.check_q(q, field=field)


def to_jsonable(obj: Any) -> Any:
    """numpy arrays and scalars -> lists and floats, recursively."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        return {k: to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def print_json(obj: Any) -> None:
    """Print ``obj`` as indented JSON on stdout."""
    json.dump(to_jsonable(obj), sys.stdout, indent=2)
    sys.stdout.write("\n")


def format_matrix(M: np.ndarray, precision: int = 6) -> str:
    """A matrix as aligned rows of fixed-point numbers."""
    M = np.round(np.atleast_2d(M), precision) + 0.0  # + 0.0: no "-0.000000"
    rows = [" ".join(f"{x: .{precision}f}" for x in row) for row in M]
    return "\n".join("  " + r for r in rows)
