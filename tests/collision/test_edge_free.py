"""The planner's edge check (conservative advancement on the sphere model) never passes a colliding edge."""

from __future__ import annotations

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.collision import CollisionChecker, Scene, check_motion


@pytest.fixture(scope="module")
def arm():
    return Arm.default()


def _clutter(seed: int) -> Scene:
    rng = np.random.default_rng(seed)
    scene = Scene.paper()
    for k in range(6):
        centre = rng.uniform([-0.3, -0.3, 0.0], [0.3, 0.3, 0.35])
        scene.add_box(f"box{k}", rng.uniform(0.02, 0.1, 3), centre)
    return scene


def test_free_edges_are_free_exactly_and_agree_with_the_sampled_check(arm) -> None:
    checker = CollisionChecker(arm, _clutter(4))
    sp = checker.spheres
    rng = np.random.default_rng(5)
    A = arm.random_configuration(600, rng)
    B = np.clip(A + 0.4 * rng.normal(size=A.shape), arm.lower, arm.upper)
    free_count = 0
    for a, b in zip(A, B, strict=True):
        free, samples = sp.edge_free(a, b)
        assert samples >= 1
        assert free == sp.motion_free(a, b)  # the same answer as the fixed-step check
        if free:
            free_count += 1
            assert check_motion(np.stack([a, b]), checker).success
    assert free_count > 20


def test_a_thin_wall_between_two_free_ends_blocks_the_edge(arm) -> None:
    scene = Scene()
    scene.add_box("foil", (0.001, 0.4, 0.4), (0.0, 0.25, 0.3))
    sp = CollisionChecker(arm, scene).spheres
    a, b = np.radians([0, 90, 0, 0, 90]), np.radians([180, 90, 0, 0, 90])
    assert sp.state_free(a) and sp.state_free(b)
    free, samples = sp.edge_free(a, b)
    assert not free and samples >= 2
    assert sp.edge_free(a, np.radians([40, 90, 0, 0, 90]))[0]
