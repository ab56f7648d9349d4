"""The per-shape speed bound of the edge check: each shape's points move no farther than it says."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from arm5_pin import Arm
from arm5_pin.collision import CollisionChecker, Scene


def test_per_shape_bounds_hold_and_the_whole_arm_bound_is_their_maximum() -> None:
    arm = Arm.default()
    sp = CollisionChecker(arm, Scene.paper()).spheres
    gj, gs, ge, _, _, sc, _ = sp._groups
    np.testing.assert_allclose(sp._group_reach.max(axis=0), sp.reach)
    # a shape is moved only by the joints above it: the base's shapes by none
    assert np.all(sp._group_reach[gj == 0] == 0.0) and np.all(sp._group_reach[gj > 0].sum(axis=1) > 0)
    model, data = arm.model, arm.model.createData()
    rng = np.random.default_rng(4)
    worst = 0.0
    for _ in range(40):
        qa = arm.random_configuration(1, rng)[0]
        qb = np.clip(qa + rng.uniform(-1.0, 1.0, arm.nq), arm.lower, arm.upper)
        rates = sp._group_reach @ np.abs(qb - qa)
        centres = []
        for s in np.linspace(0.0, 1.0, 201):
            pin.forwardKinematics(model, data, qa + s * (qb - qa))
            centres.append([data.oMi[int(gj[g])].act(sc[k]) for g in range(len(gj)) for k in range(gs[g], ge[g])])
        C = np.array(centres)  # (samples, spheres, 3)
        travelled = np.linalg.norm(np.diff(C, axis=0), axis=2).sum(axis=0)  # path length of each centre
        bound = np.repeat(rates, ge - gs)
        assert np.all(travelled <= bound * (1 + 1e-9) + 1e-12)
        worst = max(worst, float(np.max(travelled / np.maximum(bound, 1e-12))))
    assert worst > 0.3  # the bounds are not vacuous (some centre goes a good part of its bound)


def test_self_pair_bounds_hold_for_the_distance_of_every_sphere_pair_and_are_tighter_than_the_sum() -> None:
    """Along an edge, the distance of two spheres of a self pair changes by at most the pair's bound
    (the joints between its shapes only), which is well below the sum of the two shapes' bounds."""
    arm = Arm.default()
    sp = CollisionChecker(arm, Scene.paper()).spheres
    gj, gs, ge, _, _, sc, _ = sp._groups
    pa, pb = sp._pairs
    assert len(pa) > 0
    # the joints above both shapes of a pair do not count: the base yaw moves no self pair apart
    assert np.all(sp._pair_reach[:, 0] == 0.0)
    model, data = arm.model, arm.model.createData()
    rng = np.random.default_rng(5)
    worst, gain = 0.0, []
    for _ in range(30):
        qa = arm.random_configuration(1, rng)[0]
        qb = np.clip(qa + rng.uniform(-1.0, 1.0, arm.nq), arm.lower, arm.upper)
        prates = sp._pair_reach @ np.abs(qb - qa)
        rates = sp._group_reach @ np.abs(qb - qa)
        frames = []
        for s in np.linspace(0.0, 1.0, 201):
            pin.forwardKinematics(model, data, qa + s * (qb - qa))
            frames.append([data.oMi[j].copy() for j in range(model.njoints)])
        for k, (g1, g2) in enumerate(zip(pa, pb, strict=True)):
            c1 = np.array([[f[int(gj[g1])].act(sc[i]) for i in range(gs[g1], ge[g1])] for f in frames])
            c2 = np.array([[f[int(gj[g2])].act(sc[i]) for i in range(gs[g2], ge[g2])] for f in frames])
            dist = np.linalg.norm(c1[:, :, None, :] - c2[:, None, :, :], axis=-1)  # (samples, s1, s2)
            change = np.abs(np.diff(dist, axis=0)).sum(axis=0)
            assert np.all(change <= prates[k] * (1 + 1e-9) + 1e-12)
            worst = max(worst, float(change.max() / max(prates[k], 1e-12)))
            gain.append(prates[k] / max(rates[g1] + rates[g2], 1e-12))
    assert worst > 0.2  # not vacuous
    assert np.median(gain) < 0.6  # and much tighter than adding the two shapes' own bounds
