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
