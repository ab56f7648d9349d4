"""The work one IK call may take (issue 20, #4): counted, not timed (a timed test fails on a busy
machine; ``benchmarks/bench_ik.py`` and ``bench_ik_urdf.py`` time it against rtb and pink)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.ik import batch, seeds, solve_ik
from arm5_pin.ik.analytic import AnalyticIK

_spec = importlib.util.spec_from_file_location("cad_arms", Path(__file__).with_name("cad_arms.py"))
cad_arms = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cad_arms)


def test_position_mode_calls_the_closed_form_a_few_times(arm: Arm, monkeypatch: pytest.MonkeyPatch) -> None:
    """Position-mode solves of 14-45 ms against a 122 us median came from searching the approach
    elevation with one closed-form call per candidate (up to ~800); the candidates now go to the
    compiled kernel in a few batched calls, also where the in-limit elevations are a sliver."""
    calls = [0]
    kernel = AnalyticIK._kernel

    def counted_kernel(self: AnalyticIK, *args: object, **kwargs: object) -> np.ndarray:
        calls[0] += 1
        return kernel(self, *args, **kwargs)

    def counted(fn):  # noqa: ANN001, ANN202 - a compiled kernel and its counting wrapper
        def call(*args: object) -> object:
            calls[0] += 1
            return fn(*args)

        return call

    monkeypatch.setattr(AnalyticIK, "_kernel", counted_kernel)
    for module, name in ((batch, "_batch"), (seeds, "_scan_elevations")):  # the batched kernels, where called
        monkeypatch.setattr(module, name, counted(getattr(module, name)))
    sliver = np.array([0.10180567732618266, 3.324293914690569e-07, -1.5707957569069977, -0.24855057715397422, 0.6])
    Q = np.vstack((sliver, arm.random_configuration(1500, rng=11)))
    worst = 0
    for q in Q:
        calls[0] = 0
        r = solve_ik(arm, arm.fk(q)[:3, 3], "position")
        assert r.success, r.message
        worst = max(worst, calls[0])
    assert 0 < worst <= 8


def test_ur5_pose_solves_need_few_iterations() -> None:
    """The p95 of UR5 pose solves was 1.8x rtb's: runs that stopped at a +-2 pi limit (a joint
    that turns two full turns has no limit worth stopping at) and restarts. Their iterations now."""
    arm = cad_arms.make("ur5")
    Q = arm.random_configuration(300, rng=0)
    its = []
    for T in arm.fk(Q):
        r = solve_ik(arm, T, "pose")
        assert r.success and cad_arms.reaches(arm, r.q, T, "pose"), r.message
        its.append(r.iterations)
    assert np.percentile(its, 95) <= 60 and np.median(its) <= 15
