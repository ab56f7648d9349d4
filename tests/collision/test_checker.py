"""The exact checks (coal) with known answers, batched; the sphere checker's conservativeness."""

from __future__ import annotations

import numpy as np
import pytest

from arm5_pin.collision import CollisionChecker, CollisionInputError, Scene
from arm5_pin.collision.spheres import HAVE_NUMBA

UP = np.radians([90, 90, 0, 0, 90])


@pytest.fixture(scope="module")
def paper(arm) -> CollisionChecker:
    return CollisionChecker(arm, Scene.paper())


def test_upright_is_free(paper: CollisionChecker) -> None:
    assert paper.in_collision(UP) is False
    assert not paper.check(UP).in_collision
    d = paper.distance(UP)
    assert d.distance > 0.02 and d.closest is not None


def test_tool_below_the_table(arm, paper: CollisionChecker) -> None:
    q = np.radians([90, 0, 0, 0, 90])  # arm horizontal, tool pointing down
    assert arm.fk(q)[2, 3] < -0.02  # the tool is under the table top
    report = paper.check(q)
    assert report.in_collision and ("link5", "table") in report.links
    assert paper.distance(q).distance < 0


def test_two_links_touching_named(arm) -> None:
    checker = CollisionChecker(arm)  # no scene: self-collision only
    q = np.radians([90, 170, -90, -90, 90])  # wrist folded back onto the upper arm
    report = checker.check(q)
    assert report.in_collision and ("link2", "link5") in report.links
    assert "link2 / link5" in str(report)
    free = np.radians([90, 120, -60, 0, 90])
    assert not checker.check(free).in_collision


def test_distance_and_its_pair(arm) -> None:
    scene = Scene()
    tip = arm.fk(UP)[:3, 3]  # the tool points along +y
    scene.add_sphere("ball", 0.02, tip + [0.0, 0.05, 0.0])  # 5 cm ahead of it
    checker = CollisionChecker(arm, scene)
    d = checker.distance(UP)
    assert d.closest.a == "link5" and d.closest.b == "ball"
    # tool rod: radius 0.02 grown by the margin, ends 5 mm beyond tool0 -> tip of the shape at tip + 0.005
    assert d.distance == pytest.approx(0.05 - 0.02 - 0.005, abs=1e-6)


def test_batched_shapes(arm, paper: CollisionChecker, rng: np.random.Generator) -> None:
    Q = arm.random_configuration(12, rng).reshape(3, 4, 5)
    hit = paper.in_collision(Q)
    assert hit.shape == (3, 4)
    np.testing.assert_array_equal(hit.ravel(), [paper.in_collision(q) for q in Q.reshape(-1, 5)])
    reports = paper.check(Q)
    assert reports.shape == (3, 4) and [r.in_collision for r in reports.ravel()] == hit.ravel().tolist()
    dist, pair = paper.distance(Q)
    assert dist.shape == pair.shape == (3, 4)
    np.testing.assert_array_equal(dist.ravel() <= 0, hit.ravel())
    assert paper.spheres.in_collision(Q).shape == (3, 4)


def test_bad_q(paper: CollisionChecker) -> None:
    with pytest.raises(CollisionInputError, match="q"):
        paper.in_collision([0.1, 0.2])
    with pytest.raises(CollisionInputError, match="q"):
        paper.check([np.nan] * 5)
    with pytest.raises(CollisionInputError, match="scene"):
        CollisionChecker(paper.arm, scene="table")


def test_sphere_backends_agree(arm, rng: np.random.Generator) -> None:
    Q = arm.random_configuration(3000, rng)
    numpy_ = CollisionChecker(arm, Scene.paper(), backend="numpy").spheres
    assert numpy_.backend == "numpy"
    if HAVE_NUMBA:
        fast = CollisionChecker(arm, Scene.paper(), backend="numba").spheres
        for infl in (0.0, 0.01):
            np.testing.assert_array_equal(fast.in_collision(Q, infl), numpy_.in_collision(Q, infl))
    hit = numpy_.in_collision(Q, 0.0)
    assert 0.05 < hit.mean() < 0.95
    k = numpy_.first_collision(Q, 0.0)
    assert k == int(np.argmax(hit))


def _cluttered() -> Scene:
    scene = Scene.paper()
    r = np.random.default_rng(7)
    for k in range(6):
        scene.add_box(f"box{k}", r.uniform(0.03, 0.1, 3), r.uniform([-0.3, -0.3, 0.0], [0.3, 0.3, 0.4]))
    scene.add_cylinder("post", 0.02, 0.4, (0.15, -0.2, 0.2))
    scene.add_sphere("ball", 0.04, (-0.15, -0.15, 0.3))
    return scene


def test_spheres_never_call_free_what_coal_finds_in_collision_quick(arm, rng: np.random.Generator) -> None:
    checker = CollisionChecker(arm, _cluttered())
    Q = arm.random_configuration(5000, rng)
    exact = checker.in_collision(Q)
    fast = checker.spheres.in_collision(Q, inflate=0.0)
    assert 0.1 < exact.mean() < 0.9
    assert not np.any(exact & ~fast)
    assert (fast & ~exact).mean() < 0.15  # conservative, not useless


@pytest.mark.slow
def test_spheres_never_call_free_what_coal_finds_in_collision(arm) -> None:
    """At least 100,000 configurations (uniform, and close to contact) in a cluttered scene."""
    checker = CollisionChecker(arm, _cluttered())
    rng = np.random.default_rng(2024)
    Q = arm.random_configuration(100_000, rng)
    exact = checker.in_collision(Q)
    fast = checker.spheres.in_collision(Q, inflate=0.0)
    assert not np.any(exact & ~fast), Q[exact & ~fast][:3]
    # near contact: pairs of a free and a colliding sample, bisected to the boundary
    free, hit = Q[~exact][:2000], Q[exact][:2000]
    a, b = free.copy(), hit.copy()
    for _ in range(12):
        m = 0.5 * (a + b)
        h = checker.in_collision(m)
        b[h], a[~h] = m[h], m[~h]
    near = np.concatenate([a, b])  # both sides of the boundary, 2^-12 of the segment apart
    exact = checker.in_collision(near)
    assert 0.2 < exact.mean() < 0.8
    assert not np.any(exact & ~checker.spheres.in_collision(near, inflate=0.0))
