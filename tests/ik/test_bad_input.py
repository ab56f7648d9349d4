"""Bad input to the IK functions ends in the package's typed errors naming the field (issue 15, #8)."""

from __future__ import annotations

import numpy as np
import pytest

from arm5_pin import Arm, Arm5Error
from arm5_pin.ik import IKInputError, closed_form_solver, jog_step, resolved_rate, solve_ik
from arm5_pin.ik.solve import MAX_RESTARTS

Q = np.radians([30.0, 60.0, 40.0, -20.0, 90.0])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"mode": "position+axis", "roll": [0.3]}, "roll"),
        ({"mode": "position+axis", "roll": "a"}, "roll"),
        ({"max_iterations": None}, "max_iterations"),
        ({"max_iterations": "a"}, "max_iterations"),
        ({"max_iterations": float("nan")}, "max_iterations"),
        ({"max_iterations": 1.5}, "max_iterations"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"max_restarts": -1}, "max_restarts"),
        ({"max_restarts": 10**9}, "max_restarts"),
        ({"orientation_weight": 1e300}, "orientation_weight"),
        ({"orientation_weight": 1j}, "orientation_weight"),
        ({"tol_position": float("nan")}, "tol_position"),
        ({"tol_orientation": "1e-6"}, "tol_orientation"),
        ({"seed": -1}, "seed"),
        ({"seed": 0.5}, "seed"),
        ({"closed_form": "yes"}, "closed_form"),
        ({"mode": "full"}, "mode"),
        ({"mode": ["pose"]}, "mode"),
    ],
)
def test_solve_ik_refuses(arm: Arm, kwargs: dict, field: str) -> None:
    with pytest.raises(IKInputError, match=f"^{field}: "):
        solve_ik(arm, arm.fk(Q), **{"mode": "pose", **kwargs})


def test_budget_messages_name_one_field(arm: Arm) -> None:
    with pytest.raises(IKInputError) as exc:
        solve_ik(arm, arm.fk(Q), max_restarts=-1)
    assert str(exc.value) == "max_restarts: expected an integer >= 0 and <= 10000, got -1"
    assert "/" not in str(exc.value) and MAX_RESTARTS == 10_000


def test_complex_targets_and_q0_are_refused(arm: Arm) -> None:
    T = arm.fk(Q).astype(complex)
    with pytest.raises(IKInputError, match="^target: "):
        solve_ik(arm, T)
    with pytest.raises(IKInputError, match="^target: "):
        solve_ik(arm, [0.1 + 1j, 0.0, 0.2], mode="position")
    with pytest.raises(IKInputError, match="^approach: "):
        solve_ik(arm, [0.1, 0.0, 0.2], mode="position+axis", approach=[0j, 0.0, -1.0])
    with pytest.raises(Arm5Error, match="^q0: "):
        solve_ik(arm, arm.fk(Q), q0=Q.astype(complex))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"dt": "a"}, "dt"),
        ({"dt": 0.0}, "dt"),
        ({"lambda_max": float("nan")}, "lambda_max"),
        ({"lambda_max": 0.0}, "lambda_max"),
        ({"lambda_max": -0.01}, "lambda_max"),
        ({"eps": -1.0}, "eps"),
        ({"orientation_weight": 1e300}, "orientation_weight"),
        ({"mode": "x"}, "mode"),
    ],
)
def test_resolved_rate_refuses(arm: Arm, kwargs: dict, field: str) -> None:
    with pytest.raises(IKInputError, match=f"^{field}: "):
        resolved_rate(arm, Q, [0.01, 0.0, 0.0], **kwargs)


def test_resolved_rate_refuses_complex_twists(arm: Arm) -> None:
    with pytest.raises(IKInputError, match="^linear: "):
        resolved_rate(arm, Q, [0.01j, 0.0, 0.0])


@pytest.mark.parametrize("dt", ["a", float("nan"), 0.0, -0.02, None])
def test_jog_step_refuses_bad_dt(arm: Arm, dt: object) -> None:
    with pytest.raises(IKInputError, match="^dt: "):
        jog_step(arm, Q, [0.01, 0.0, 0.0], dt=dt)


def test_closed_form_refuses_bad_input(arm: Arm) -> None:
    cf = closed_form_solver(arm)
    T = arm.fk(Q)
    p, a, x = T[:3, 3], T[:3, 2], T[:3, 0]
    with pytest.raises(IKInputError, match=r"^q0: expected 5 values"):
        cf.solve(p, a, x, q0=Q[:4])
    for bad, field in (
        ((np.array([np.nan, 0.0, 0.1]), a, x, Q), "position"),
        ((p, np.array([0.0, np.inf, -1.0]), x, Q), "approach"),
        ((p, a, np.array([np.nan, 0.0, 0.0]), Q), "x_axis"),
        ((p, a, x, np.full(5, np.nan)), "q0"),
    ):
        with pytest.raises(IKInputError, match=f"^{field}: "):
            cf.solve(*bad[:3], q0=bad[3])
    with pytest.raises(IKInputError, match="^position: "):
        cf.solve([1j, 0.0, 0.1], a)
    T_nan = np.repeat(T[None], 3, axis=0)
    T_nan[1, 0, 3] = np.nan
    with pytest.raises(IKInputError, match="^T: "):
        cf.solve_pose_batch(T_nan)
    with pytest.raises(IKInputError, match="^q0: "):
        cf.solve_pose_batch(T_nan[:1], q0=Q[:4])
    with pytest.raises(IKInputError, match="^T: "):
        cf.solve_pose(T[:3])


def test_complex_joint_angles_to_the_rates_are_refused(arm: Arm) -> None:
    with pytest.raises(IKInputError, match="^q: "):
        resolved_rate(arm, Q.astype(complex), [0.01, 0.0, 0.0])
    with pytest.raises(IKInputError, match="^q: "):
        jog_step(arm, Q.astype(complex), [0.01, 0.0, 0.0])


@pytest.mark.parametrize("value", ["a", float("nan"), 0.0, -1.0, 1j])
def test_solve_path_refuses_bad_jump_threshold(arm: Arm, value: object) -> None:
    from arm5_pin.ik import solve_path

    with pytest.raises(IKInputError, match="^jump_threshold: "):
        solve_path(arm, [arm.fk(Q)], jump_threshold=value)


@pytest.mark.parametrize(
    "s", [["0", "0.5", "1"], [], np.array([]), "0.5", [True, False], [0.0, None, 1.0], [[0.0, 1.0]], {"a": 1}]
)
def test_cartesian_path_refuses_bad_path_parameters(arm: Arm, s: object) -> None:
    """Issue 20 #18: strings, booleans, an empty ``s`` are a typed error naming ``s``."""
    from arm5_pin.ik import cartesian_path

    T0 = arm.fk(Q)
    with pytest.raises(IKInputError, match="^s: "):
        cartesian_path(arm, T0, T0, s)


@pytest.mark.parametrize(
    ("target", "mode"),
    [
        (["0.1", "0.0", "0.2"], "position"),
        ("0.1 0.0 0.2", "position"),
        ([True, 0.0, 0.2], "position"),
        ([True, False, True], "position"),
        ([0.1, None, 0.2], "position"),
        (np.array([1, 0, 1], dtype=bool), "position"),
    ],
)
def test_solve_ik_refuses_non_numbers_as_targets(arm: Arm, target: object, mode: str) -> None:
    with pytest.raises(IKInputError, match="^target: "):
        solve_ik(arm, target, mode)


def test_solve_ik_refuses_non_numbers_elsewhere(arm: Arm) -> None:
    T = arm.fk(Q)
    rows = T.tolist()
    rows[0][3] = True
    with pytest.raises(IKInputError, match="^target: "):
        solve_ik(arm, rows, "pose")
    with pytest.raises(IKInputError, match="^approach: "):
        solve_ik(arm, T[:3, 3], "position+axis", approach=[False, False, True])
    with pytest.raises(IKInputError, match="^approach: "):
        solve_ik(arm, T[:3, 3], "position+axis", approach=["0", "0", "1"])
    with pytest.raises(Arm5Error, match="^q0: "):
        solve_ik(arm, T, q0=[str(v) for v in Q])
    with pytest.raises(Arm5Error, match="^q0: "):
        solve_ik(arm, T, q0=[True, 1.0, 0.5, 0.0, 1.0])
    with pytest.raises(IKInputError, match="^roll: "):
        solve_ik(arm, T, "position+axis", roll=True)


def test_paths_refuse_non_numbers(arm: Arm) -> None:
    from arm5_pin.ik import cartesian_path, solve_path

    T0 = arm.fk(Q)
    with pytest.raises(IKInputError, match="^times: "):
        cartesian_path(arm, T0, T0, [0.0, 1.0], times=["0", "1"])
    with pytest.raises(IKInputError, match="^times: "):
        cartesian_path(arm, T0, T0, [0.0, 1.0], times=[])
    with pytest.raises(IKInputError, match="^via: "):
        cartesian_path(arm, T0, T0, [0.0, 1.0], kind="arc", via=["0.1", "0", "0.2"])
    with pytest.raises(IKInputError, match="^targets: "):
        solve_path(arm, [["0.1", "0", "0.2"]], "position")
    with pytest.raises(IKInputError, match="^targets: "):
        solve_path(arm, "abc", "position")
    with pytest.raises(IKInputError, match="^T0: "):
        cartesian_path(arm, "pose", T0, [0.0, 1.0])
