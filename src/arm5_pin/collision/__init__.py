"""Collisions: the arm's shapes (coal), a scene around it, exact and fast checks, continuous motion checks.

* :class:`Scene` -- planes, boxes, cylinders, spheres and meshes in ``base_link`` (TOML or Python);
  :meth:`Scene.paper` is the paper's Figure 3;
* :class:`CollisionChecker` -- ``in_collision``, ``check``, ``distance`` (Pinocchio + coal), and
  ``checker.spheres``, the conservative batched sphere check;
* :func:`check_motion` -- a trajectory or joint path checked continuously;
  :func:`filter_ik` -- the collision-free IK answers for a tool target.
"""

from .checker import CollisionChecker, CollisionReport, Contact, DistanceReport
from .errors import CollisionDataError, CollisionInputError
from .geometry import CollisionData, arm_geometry, collision_data, write_collision_data
from .motion import MotionReport, check_motion, filter_ik
from .scene import Scene, SceneObject
from .spheres import SphereChecker

__all__ = [
    "CollisionChecker",
    "CollisionData",
    "CollisionDataError",
    "CollisionInputError",
    "CollisionReport",
    "Contact",
    "DistanceReport",
    "MotionReport",
    "Scene",
    "SceneObject",
    "SphereChecker",
    "arm_geometry",
    "check_motion",
    "collision_data",
    "filter_ik",
    "write_collision_data",
]
