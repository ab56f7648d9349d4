"""The seam between the closed form and the solver: ``starts(task, q0)`` and its default."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from arm5_pin import Arm
from arm5_pin.ik import solve_ik
from arm5_pin.ik.analytic import AnalyticIK
from arm5_pin.ik.context import _context
from arm5_pin.ik.seeds import (
    ClosedFormStarts,
    SeedStarts,
    inside_seeds,
    needs_sweep,
    outside_seeds,
    seeds,
    settles,
    sweep,
)
from arm5_pin.ik.targets import Task, parse_task

_spec = importlib.util.spec_from_file_location("cad_arms", Path(__file__).with_name("cad_arms.py"))
cad_arms = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cad_arms)


class EagerPaperForm(ClosedFormStarts):
    """Another family's closed form as the seam sees it: only ``seeds`` and ``task_axis_error``
    (the paper's, eagerly), ``starts`` from the default. Its other public attributes are the
    paper's (the solver's quick answers use them); a private one is refused."""

    def __init__(self, real: AnalyticIK) -> None:
        self.real = real
        self.calls = 0

    def seeds(self, task: Task, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.calls += 1
        return self.real.seeds(task, q0)

    def task_axis_error(self, task: Task) -> float:
        return self.real.task_axis_error(task)

    def __getattr__(self, name: str) -> object:
        if name.startswith("_"):
            raise AttributeError(f"the solver reached for the closed form's private {name!r}")
        return getattr(self.real, name)


def _targets(arm: Arm, n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    qs = arm.lower + (arm.upper - arm.lower) * rng.random((n, arm.nq))
    return [arm.fk(q) for q in qs]


def test_a_family_giving_only_seeds_and_axis_error_solves_as_the_paper_form() -> None:
    ref_arm, toy_arm = Arm.default(), Arm.default()
    ctx = _context(toy_arm)
    toy = EagerPaperForm(ctx.analytic)
    ctx.analytic = toy
    assert ctx.axis_context is ctx
    rng = np.random.default_rng(3)
    for T in _targets(ref_arm, 40):
        q0 = ref_arm.lower + (ref_arm.upper - ref_arm.lower) * rng.random(5)
        for mode in ("pose", "position", "position+axis"):
            target = T[:3, 3].copy() if mode == "position" else T
            a = solve_ik(ref_arm, target, mode, q0=q0)
            b = solve_ik(toy_arm, target, mode, q0=q0)
            assert a.success and b.success, (mode, a.message, b.message)
            assert np.array_equal(a.q, b.q), mode
            assert (a.status, a.iterations, a.restarts, a.message) == (b.status, b.iterations, b.restarts, b.message)
            assert a.axis_error == b.axis_error or (math.isnan(a.axis_error) and math.isnan(b.axis_error))
    assert toy.calls > 0


def test_a_family_that_cannot_settle_a_task_still_fails_it_as_the_paper_form() -> None:
    # an approach 0.2 rad out of the arm's plane, and a pose reachable only outside the limits
    ref_arm, toy_arm = Arm.default(), Arm.default()
    ctx = _context(toy_arm)
    ctx.analytic = EagerPaperForm(ctx.analytic)
    T = ref_arm.fk(np.radians([30.0, 60.0, 40.0, -20.0, 90.0]))
    z = T[:3, 2] + 0.2 * np.cross(T[:3, 2], [0.0, 0.0, 1.0])
    for target, mode, kw in ((T[:3, 3], "position+axis", {"approach": z / np.linalg.norm(z)}),):
        a = solve_ik(ref_arm, target, mode, **kw)
        b = solve_ik(toy_arm, target, mode, **kw)
        assert not a.success and not b.success
        assert a.status == b.status
        assert abs(a.axis_error - b.axis_error) < 1e-12


def test_from_seeds_splits_the_rows_and_settles_nothing() -> None:
    Q = np.arange(12.0).reshape(4, 3)
    st = SeedStarts.from_seeds(Q, [True, False, True, False], 0.25)
    assert st.axis_error == 0.25
    assert np.array_equal(st.inside, Q[[0, 2]])
    assert np.array_equal(st.outside(), Q[[1, 3]])
    S, s_in = st.sweep()
    assert S.shape == (0, 3) and s_in.shape == (0,)
    assert not st.settles(np.zeros(3))
    assert SeedStarts.from_seeds(Q, np.ones(4, bool), 0.0, settled=True).settles(np.zeros(3))
    R, r_in = st.rows()
    assert np.array_equal(R, Q[[0, 2, 1, 3]]) and r_in.tolist() == [True, True, False, False]
    with pytest.raises(ValueError, match="flags"):
        SeedStarts.from_seeds(Q, [True], 0.0)


def test_the_base_class_asks_a_family_for_its_two_methods() -> None:
    task = parse_task("position", [0.1, 0.0, 0.1])
    with pytest.raises(NotImplementedError):
        ClosedFormStarts().starts(task, np.zeros(5))


@pytest.mark.parametrize("key", ["paper", "so100", "so101"])
@pytest.mark.parametrize("mode", ["pose", "position", "position+axis"])
def test_the_paper_forms_stages_are_its_seeds(key: str, mode: str) -> None:
    arm = cad_arms.make(key)
    ctx = _context(arm)
    cf, centre = ctx.analytic, ctx.centre
    frame = None if ctx.axis_context is ctx else ctx.approach_rotation
    rng = np.random.default_rng(11)
    outside = 0
    for T in _targets(arm, 12):
        q0 = arm.lower + (arm.upper - arm.lower) * rng.random(5)
        task = parse_task(mode, T[:3, 3] if mode == "position" else T, approach_frame=frame)
        st = cf.starts(task, q0)
        assert np.array_equal(st.inside, inside_seeds(cf, task, q0))
        out = st.outside()
        assert out is st.outside()  # computed once
        assert np.array_equal(out, outside_seeds(cf, task, q0))
        outside += len(out) > 0
        S, s_in = st.sweep()
        if needs_sweep(cf, task):
            S_ref, in_ref = sweep(cf, task, q0)
            assert np.array_equal(S, S_ref) and np.array_equal(s_in, in_ref)
        else:
            assert S.shape == (0, 5) and s_in.shape == (0,)
        assert st.settles(centre) == settles(cf, task, st.axis_error, centre)
        Q, inside = cf.seeds(task, q0)
        Q_ref, inside_ref = seeds(cf, task, q0)
        assert np.array_equal(Q, Q_ref) and np.array_equal(inside, inside_ref)
        assert st.axis_error == cf.task_axis_error(task) or math.isnan(st.axis_error)
    if key == "paper" and mode != "position":
        assert outside > 0  # the stage is exercised, not only its empty case


def test_the_roll_search_is_a_stage_of_its_own_on_a_tool_off_the_roll_axis() -> None:
    arm = cad_arms.make("so101")
    ctx = _context(arm)
    cf = ctx.analytic
    found = 0
    for q in arm.random_configuration(10, rng=5):
        task = parse_task("position+axis", arm.fk(q), approach_frame=ctx.approach_rotation)
        st = cf.starts(task, q)
        assert needs_sweep(cf, task) and math.isnan(st.axis_error)
        S, s_in = st.sweep()
        S_ref, in_ref = sweep(cf, task, q)
        assert np.array_equal(S, S_ref) and np.array_equal(s_in, in_ref)
        assert st.sweep()[0] is S  # computed once
        found += len(S) > 0
        Q, inside = cf.seeds(task, q)
        Q_ref, inside_ref = seeds(cf, task, q)
        assert np.array_equal(Q, Q_ref) and np.array_equal(inside, inside_ref)
    assert found >= 8
