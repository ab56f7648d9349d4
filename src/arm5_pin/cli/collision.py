"""``arm5 check-collision``: is a configuration free in a scene, which pairs collide, how far apart.

Also the ``--scene`` option shared by ``plan``, ``view`` and ``animate``: a scene TOML file
(see :mod:`arm5_pin.collision.scene`) or the word ``paper`` for the paper's scene.
"""

from __future__ import annotations

import argparse

from ._common import add_joint_arguments, add_params_argument, joint_values, load_arm, print_json


def add_scene_argument(parser: argparse.ArgumentParser, help_extra: str = "") -> None:
    """``--scene FILE``: a scene TOML file, or ``paper`` for the paper's Figure 3."""
    parser.add_argument(
        "--scene",
        metavar="FILE",
        help="obstacles around the arm: a scene TOML file (m, base_link), or 'paper' for the paper's "
        "table, conveyor and discharge station" + help_extra,
    )


def load_scene(value: str | None):
    """The :class:`~arm5_pin.collision.Scene` named by ``--scene`` (None: no scene)."""
    from ..collision import Scene

    if value is None:
        return None
    if value == "":
        raise ValueError("--scene: an empty file name")
    if value == "paper":
        return Scene.paper()
    return Scene.from_file(value)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "check-collision",
        help="check a configuration for self- and scene collisions (exit 1 if in collision)",
        description="Check the joint configuration Q exactly (Pinocchio + coal) against the arm's own "
        "links and the scene's objects: print the colliding pairs, the minimum distance and the "
        "closest pair. Exit code 1 when in collision.",
    )
    add_joint_arguments(p)
    add_scene_argument(p, " (default: self-collisions only)")
    p.add_argument("--json", action="store_true", help="print the answer as JSON")
    add_params_argument(p)
    p.set_defaults(func=cmd_check_collision)


def cmd_check_collision(args: argparse.Namespace) -> int:
    from ..collision import CollisionChecker

    arm = load_arm(args)
    q = joint_values(args.q, arm, args.deg)
    checker = CollisionChecker(arm, load_scene(args.scene))
    report = checker.check(q)
    dist = checker.distance(q)
    closest = dist.closest
    if args.json:
        print_json(
            {
                "in_collision": report.in_collision,
                "pairs": [[c.a, c.b] for c in report.contacts],
                "min_distance_m": dist.distance if closest is not None else None,
                "closest": None if closest is None else [closest.a, closest.b],
                "scene": [obj.name for obj in checker.scene],
            }
        )
    else:
        print(report)
        if closest is not None:
            print(f"minimum distance {dist.distance * 1e3:.1f} mm ({closest})")
    return 1 if report.in_collision else 0
