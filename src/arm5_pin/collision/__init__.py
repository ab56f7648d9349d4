"""Collisions: the arm's shapes (coal), a scene around it, exact and fast checks, continuous motion checks.

* :class:`Scene` -- planes, boxes, cylinders, spheres and meshes in ``base_link`` (TOML or Python);
  :meth:`Scene.paper` is the paper's Figure 3;
* :class:`CollisionChecker` -- ``in_collision``, ``check``, ``distance`` (Pinocchio + coal), and
  ``checker.spheres``, the conservative batched sphere check;
* :class:`CollisionQuery` -- the interface the IK, trajectories, motions, the jog, the bridge and
  the panel take (:mod:`.query`); :func:`is_free` -- the one meaning of free;
* :func:`check_motion` -- a trajectory or joint path checked continuously;
  :func:`filter_ik` -- the collision-free IK answers for a tool target.
"""

from .checker import CollisionChecker
from .errors import CollisionDataError, CollisionInputError
from .geometry import CollisionData, arm_geometry, collision_data, write_collision_data
from .motion import IKFilterResult, IKFilterStatus, MotionReport, check_motion, filter_ik
from .query import (
    CollisionQuery,
    CollisionReport,
    CollisionStatus,
    Contact,
    DistanceReport,
    as_query,
    free_rows,
    is_free,
)
from .scene import Scene, SceneObject
from .spheres import SphereChecker

__all__ = [
    "CollisionChecker",
    "CollisionData",
    "CollisionDataError",
    "CollisionInputError",
    "CollisionQuery",
    "CollisionReport",
    "CollisionStatus",
    "Contact",
    "DistanceReport",
    "IKFilterResult",
    "IKFilterStatus",
    "MotionReport",
    "Scene",
    "SceneObject",
    "SphereChecker",
    "arm_geometry",
    "as_query",
    "check_motion",
    "collision_data",
    "filter_ik",
    "free_rows",
    "is_free",
    "write_collision_data",
]
