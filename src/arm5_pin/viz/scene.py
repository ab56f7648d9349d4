"""The objects of a collision scene drawn in meshcat: one drawing for the viewer and the control panel.

:func:`draw_scene` puts every object of an :class:`arm5_pin.collision.Scene` below a meshcat
node, at its pose in ``base_link`` (m), in one material (:data:`SCENE_COLOUR`,
:data:`SCENE_OPACITY`): boxes, cylinders and spheres as they are; a plane as a thin square slab
just under it (its solid side is below); a mesh as its convex hull, what the collision checks
use (its bounding box where the hull is flat). :func:`scene_geometry` gives the meshcat
geometry and pose of one object.

Example:
    >>> from arm5_pin.collision import Scene
    >>> geometry, pose = scene_geometry(next(iter(Scene.paper())), slab=1.0)
    >>> type(geometry).__name__, pose.shape
    ('Box', (4, 4))
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)  # pyzmq's, when meshcat is imported
    import meshcat.geometry as mg

#: Colour of the scene's objects (0xRRGGBB) and their opacity (1: opaque).
SCENE_COLOUR = 0x9A8B70
SCENE_OPACITY = 0.85
#: Thickness (m) of the slab that shows a plane.
SLAB_THICKNESS = 0.005
#: meshcat's cylinders run along y, the scene's along z: this turns one into the other.
_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])


def scene_geometry(obj: Any, slab: float) -> tuple[Any, np.ndarray]:
    """The meshcat geometry of one scene object and its pose (4x4, m, ``base_link``).

    Args:
        obj: A :class:`~arm5_pin.collision.SceneObject`.
        slab: Side (m) of the square slab that shows a plane.
    """
    T = np.asarray(obj.pose, dtype=float).copy()
    if obj.kind == "plane":  # the half space below: a slab under the plane
        normal, offset = np.asarray(obj.params[:3], dtype=float), float(obj.params[3])
        T = _frame_with_z_axis(normal)
        T[:3, 3] = normal * (offset - 0.5 * SLAB_THICKNESS)
        return mg.Box((slab, slab, SLAB_THICKNESS)), T
    if obj.kind == "box":
        return mg.Box(list(obj.params)), T
    if obj.kind == "cylinder":
        return mg.Cylinder(float(obj.params[1]), float(obj.params[0])), T @ _Y_TO_Z
    if obj.kind == "sphere":
        return mg.Sphere(float(obj.params[0])), T
    hull = _hull_geometry(obj)
    if hull is None:  # a flat hull: its bounding box
        return mg.Box(list(obj.params)), obj.box_pose()
    return hull, T


def draw_scene(
    vis: Any, scene: Any, *, slab: float = 1.0, colour: int = SCENE_COLOUR, opacity: float = SCENE_OPACITY
) -> None:
    """Draw every object of ``scene`` below the meshcat node ``vis`` as ``<vis>/<object name>``.

    Args:
        vis: A meshcat visualizer or node (``vis["scene"]``).
        scene: An :class:`arm5_pin.collision.Scene`.
        slab: Side (m) of the slab that shows a plane (the viewer and the panel use 2.4 reach).
        colour, opacity: The material (0xRRGGBB, 0..1).
    """
    material = mg.MeshPhongMaterial(color=colour, opacity=opacity, transparent=opacity < 1)
    for obj in scene:
        geometry, pose = scene_geometry(obj, slab)
        vis[obj.name].set_object(geometry, material)
        vis[obj.name].set_transform(pose)


def _hull_geometry(obj: Any) -> Any:
    """The convex hull of a scene mesh as a triangle mesh; None if degenerate."""
    from scipy.spatial import ConvexHull, QhullError

    pts = np.asarray(obj.geometry.points(), dtype=float).reshape(-1, 3)
    try:
        hull = ConvexHull(pts)
    except (QhullError, ValueError):
        return None
    return mg.TriangularMeshGeometry(pts, hull.simplices)


def _frame_with_z_axis(z: np.ndarray) -> np.ndarray:
    """A pose whose z axis is the unit vector ``z`` (any x)."""
    z = np.asarray(z, dtype=float) / float(np.linalg.norm(z))
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, np.cross(z, x), z
    return T


__all__ = ["SCENE_COLOUR", "SCENE_OPACITY", "draw_scene", "scene_geometry"]
