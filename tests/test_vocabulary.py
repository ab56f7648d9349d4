"""One vocabulary: every result has a status enum and a derived success, results are built by
keyword, the public signatures use one name per quantity, and the old names still work (with a
DeprecationWarning) for one release."""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
import re
import warnings
from dataclasses import replace
from enum import StrEnum

import numpy as np
import pytest

import arm5_pin
from arm5_pin import Arm, ArmParams
from arm5_pin._deprecation import UNSET
from arm5_pin.collision import CollisionChecker, Scene, check_motion, filter_ik
from arm5_pin.description.servos import servo_model
from arm5_pin.dynamics.check import check_pose
from arm5_pin.ik import cartesian_path, closed_form_solver, line_poses, resolved_rate, solve_ik, solve_path
from arm5_pin.ik.solve import ik_candidates
from arm5_pin.kinematics.crosscheck import cross_validate
from arm5_pin.motion import plan_cartesian
from arm5_pin.planning import plan_path
from arm5_pin.trajectory import TimeScaling, plan_move
from arm5_pin.viz.viewer import trajectory_samples

Q0 = np.radians([30.0, 60.0, -30.0, -20.0, 90.0])  # clear of the wall
QF = np.radians([50.0, 70.0, -20.0, -30.0, 60.0])

#: Names of quantities that have a new name (old -> new), refused in public signatures.
OLD_NAMES = {
    "q_start": "q0",
    "q_ref": "q0",
    "ref": "q0",
    "T_start": "T0",
    "T_end": "Tf",
    "fps": "rate_hz",
    "tolerance": "tol",
    "max_speed": "linear_speed_limit / velocity_limit",
    "max_acceleration": "linear_acceleration_limit / acceleration_limit",
    "max_jerk": "jerk_limit",
    "max_angular_speed": "angular_speed_limit",
    "max_angular_acceleration": "angular_acceleration_limit",
}
#: The packages whose public API this vocabulary covers.
PACKAGES = ("ik", "trajectory", "motion", "planning", "collision", "viz", "calibration", "dynamics", "kinematics")


@pytest.fixture(scope="module")
def checker(arm: Arm) -> CollisionChecker:
    scene = Scene()
    scene.add_box("wall", (0.01, 0.4, 0.4), (0.0, 0.25, 0.3))  # across yaw 90 deg
    return CollisionChecker(arm, scene)


def _results(arm: Arm, checker: CollisionChecker) -> dict[str, object]:
    T0 = arm.fk(Q0)
    Tf = T0.copy()
    Tf[2, 3] -= 0.03
    servo = servo_model("MG996R", 4.8)
    p = ArmParams.default()
    servo_arm = Arm(replace(p, joints=tuple(replace(j, servo_model=servo) for j in p.joints)))
    return {
        "IKResult": solve_ik(arm, T0),
        "PathResult": cartesian_path(arm, T0, Tf, np.linspace(0.0, 1.0, 5)),
        "RateResult": resolved_rate(arm, Q0, [0.01, 0.0, 0.0], mode="position"),
        "CartesianMotion": plan_cartesian(arm, T0, Tf, q0=Q0),
        "MotionReport": check_motion(
            np.stack([np.radians([0, 90, 0, 0, 90]), np.radians([180, 90, 0, 0, 90])]), checker
        ),
        "CollisionReport": checker.check(Q0),
        "IKFilterResult": filter_ik(arm, T0, checker, q0=Q0),
        "PlanResult": plan_path(arm, np.radians([30, 90, 0, 0, 90]), np.radians([60, 90, 0, 0, 90]), checker),
        "TorqueReport": check_pose(servo_arm, np.radians([90.0, 0.0, 0.0, 0.0, 90.0])),
        "CheckReport": cross_validate(arm, samples=5),
    }


def test_every_result_has_a_status_enum_and_a_derived_success(arm: Arm, checker: CollisionChecker) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # the library itself uses no old name
        results = _results(arm, checker)
    for name, r in results.items():
        assert type(r).__name__ == name
        assert isinstance(r.status, StrEnum), name
        assert type(r.success) is bool, name
        assert dataclasses.is_dataclass(r) and all(f.kw_only for f in dataclasses.fields(r)), f"{name}: by keyword"
    # success means the one status that is a success (a torque check of no servo is one too)
    assert results["IKResult"].success and results["IKResult"].status == "converged"
    assert results["PathResult"].success and results["PathResult"].status == "solved"
    assert results["PathResult"].sample_success.shape == (5,) and results["PathResult"].sample_success.all()
    assert results["CartesianMotion"].success and results["CartesianMotion"].status == "solved"
    assert not results["MotionReport"].success and results["MotionReport"].status == "collision"
    assert results["IKFilterResult"].success and results["IKFilterResult"].status == "ok"
    assert results["PlanResult"].success and results["PlanResult"].status == "solved"
    assert results["TorqueReport"].success and results["TorqueReport"].status == "within"
    assert results["CheckReport"].success and results["CheckReport"].status == "agree"
    assert results["RateResult"].success and results["RateResult"].status == "tracked"
    assert results["CollisionReport"].success and results["CollisionReport"].status == "free"


def test_a_path_result_is_true_only_when_it_succeeds(arm: Arm) -> None:
    """``if path.success:`` works: the per-sample array is ``sample_success``."""
    T0 = arm.fk(Q0)
    far = T0.copy()
    far[:3, 3] = [0.0, 0.6, 0.1]  # beyond the reach
    res = cartesian_path(arm, T0, far, np.linspace(0.0, 1.0, 5), mode="position")
    assert res.success is False and res.status == "ik_failed"
    assert res.sample_success[0] and not res.sample_success[-1]
    with pytest.warns(DeprecationWarning, match=r"PathResult\.ok is deprecated: use \.success"):
        assert res.ok is False


def test_results_are_built_by_keyword() -> None:
    from arm5_pin.planning import PlanResult, PlanStatus

    with pytest.raises(TypeError):
        PlanResult(PlanStatus.NO_PATH, None, None, 0.0, 0.0, 0, 0, "no path")  # type: ignore[misc]
    r = PlanResult(status=PlanStatus.NO_PATH, planning_time=0.0, total_time=0.0, message="no path")
    assert not r.success and r.qf is None


def _public_callables():
    for pkg in PACKAGES:
        package = importlib.import_module(f"arm5_pin.{pkg}")
        for info in pkgutil.walk_packages(package.__path__, prefix=f"arm5_pin.{pkg}."):
            if any(part.startswith("_") for part in info.name.split(".")[2:]):
                continue
            module = importlib.import_module(info.name)
            for name, obj in vars(module).items():
                if name.startswith("_") or getattr(obj, "__module__", None) != info.name:
                    continue
                if inspect.isfunction(obj) and not getattr(obj, "__deprecated__", False):
                    yield f"{info.name}.{name}", name, obj
                elif inspect.isclass(obj):
                    for attr, member in vars(obj).items():
                        func = getattr(member, "__func__", member)
                        if attr == "__init__" and dataclasses.is_dataclass(obj):
                            continue  # a dataclass's fields are its attributes, not keyword arguments
                        if inspect.isfunction(func) and (not attr.startswith("_") or attr == "__init__"):
                            yield f"{info.name}.{name}.{attr}", f"{name}.{attr}", func


def test_public_signatures_use_one_name_per_quantity() -> None:
    seen, bad = 0, []
    for where, _short, func in _public_callables():
        seen += 1
        for p in inspect.signature(func).parameters.values():
            deprecated = p.kind is p.KEYWORD_ONLY and p.default is UNSET
            if p.name in OLD_NAMES and not deprecated:
                bad.append(f"{where}({p.name}): use {OLD_NAMES[p.name]}")
    assert seen > 200, "the walk found too few functions"
    assert not bad, "\n".join(bad)


def test_old_keywords_still_work_with_a_warning(arm: Arm, checker: CollisionChecker) -> None:
    T0 = arm.fk(Q0)
    Tf = T0.copy()
    Tf[2, 3] -= 0.03
    s = np.linspace(0.0, 1.0, 5)
    cf = closed_form_solver(arm)
    free_q = np.radians([30, 90, 0, 0, 90])
    old_calls = {
        "plan_cartesian(T_start": lambda: plan_cartesian(arm, T_start=T0, T_end=Tf, q0=Q0).trajectory.duration,
        "plan_cartesian(max_speed": lambda: plan_cartesian(arm, T0, Tf, q0=Q0, max_speed=0.02).trajectory.duration,
        "cartesian_path(T_start": lambda: cartesian_path(arm, T_start=T0, T_end=Tf, s=s).q,
        "line_poses(T_start": lambda: line_poses(T_start=T0, T_end=Tf, s=s),
        "check_motion(tolerance": lambda: check_motion(np.stack([Q0, QF]), checker, tolerance=1e-3).min_clearance,
        "CollisionChecker.check_motion(tolerance": lambda: (
            checker.check_motion(np.stack([Q0, QF]), tolerance=1e-3).checks
        ),
        "filter_ik(q_ref": lambda: filter_ik(arm, T0, checker, q_ref=Q0).q,
        "ik_candidates(q_ref": lambda: ik_candidates(arm, T0, "pose", q_ref=Q0),
        "plan_path(q_start": lambda: (
            plan_path(arm, q_start=free_q, goal=np.radians([60, 90, 0, 0, 90]), checker=checker).path
        ),
        "TimeScaling.from_limits(max_speed": lambda: (
            TimeScaling.from_limits(0.2, max_speed=0.1, max_acceleration=0.5).duration
        ),
        "AnalyticIK.solve_pose(q_ref": lambda: cf.solve_pose(T0, q_ref=Q0),
        "AnalyticIK.solve(q_ref": lambda: cf.solve(T0[:3, 3], T0[:3, 2], q_ref=Q0),
        "AnalyticIK.solve_pose_batch(q_ref": lambda: cf.solve_pose_batch(T0[None], q_ref=Q0)[0],
        "trajectory_samples(fps": lambda: trajectory_samples(arm, plan_move(Q0, QF, arm=arm), fps=10.0)[0],
    }
    new_calls = {
        "plan_cartesian(T_start": lambda: plan_cartesian(arm, T0=T0, Tf=Tf, q0=Q0).trajectory.duration,
        "plan_cartesian(max_speed": lambda: (
            plan_cartesian(arm, T0, Tf, q0=Q0, linear_speed_limit=0.02).trajectory.duration
        ),
        "cartesian_path(T_start": lambda: cartesian_path(arm, T0=T0, Tf=Tf, s=s).q,
        "line_poses(T_start": lambda: line_poses(T0=T0, Tf=Tf, s=s),
        "check_motion(tolerance": lambda: check_motion(np.stack([Q0, QF]), checker, tol=1e-3).min_clearance,
        "CollisionChecker.check_motion(tolerance": lambda: checker.check_motion(np.stack([Q0, QF]), tol=1e-3).checks,
        "filter_ik(q_ref": lambda: filter_ik(arm, T0, checker, q0=Q0).q,
        "ik_candidates(q_ref": lambda: ik_candidates(arm, T0, "pose", q0=Q0),
        "plan_path(q_start": lambda: (
            plan_path(arm, q0=free_q, goal=np.radians([60, 90, 0, 0, 90]), checker=checker).path
        ),
        "TimeScaling.from_limits(max_speed": lambda: (
            TimeScaling.from_limits(0.2, velocity_limit=0.1, acceleration_limit=0.5).duration
        ),
        "AnalyticIK.solve_pose(q_ref": lambda: cf.solve_pose(T0, q0=Q0),
        "AnalyticIK.solve(q_ref": lambda: cf.solve(T0[:3, 3], T0[:3, 2], q0=Q0),
        "AnalyticIK.solve_pose_batch(q_ref": lambda: cf.solve_pose_batch(T0[None], q0=Q0)[0],
        "trajectory_samples(fps": lambda: trajectory_samples(arm, plan_move(Q0, QF, arm=arm), rate_hz=10.0)[0],
    }
    for key, call in old_calls.items():
        with pytest.warns(DeprecationWarning, match=r"\(\w+=\.\.\.\) is deprecated: use \w+=") as caught:
            old = call()
        assert caught[0].filename == __file__, key
        assert any(key.split("(")[1] in str(w.message) for w in caught), key
        with warnings.catch_warnings():
            warnings.simplefilter("error", DeprecationWarning)
            new = new_calls[key]()
        np.testing.assert_allclose(np.asarray(old, dtype=float), np.asarray(new, dtype=float), rtol=1e-9, err_msg=key)


def test_old_attributes_still_work_with_a_warning(arm: Arm, checker: CollisionChecker) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        results = _results(arm, checker)
    for name, old, new in (
        ("PathResult", "ok", "success"),
        ("CartesianMotion", "ok", "success"),
        ("MotionReport", "free", "success"),
        ("TorqueReport", "ok", "success"),
        ("CheckReport", "ok", "success"),
        ("PlanResult", "goal", "qf"),
    ):
        r = results[name]
        with pytest.warns(DeprecationWarning, match=rf"{name}\.{old} is deprecated: use \.{new}"):
            value = getattr(r, old)
        assert value is getattr(r, new)


def test_the_vocabulary_reaches_the_top_level_names() -> None:
    """The names the package's own top level shows are the new ones (the docs tests run the docs)."""
    assert "q0" in inspect.signature(plan_path).parameters and "goal" in inspect.signature(plan_path).parameters
    assert {"T0", "Tf", "linear_speed_limit"} <= set(inspect.signature(plan_cartesian).parameters)
    assert "sample_success" in dir(arm5_pin.ik.PathResult)
    assert solve_path is arm5_pin.ik.solve_path


def test_the_readme_conventions_name_the_signatures_names() -> None:
    from pathlib import Path

    readme = (Path(__file__).parents[1] / "README.md").read_text()
    row = next(line for line in readme.splitlines() if line.startswith("| names |"))
    named = set(re.findall(r"`(\w+)`", row)) - {"DeprecationWarning"}
    params = {
        p
        for f in (plan_path, plan_move, plan_cartesian, solve_ik, check_motion, trajectory_samples, cartesian_path)
        for p in inspect.signature(f).parameters
    }
    assert {"q0", "qf", "T0", "Tf", "target", "velocity_limit", "linear_speed_limit", "tol", "rate_hz"} <= named
    assert named <= params, f"named in the README but no parameter: {named - params}"
    assert not named & set(OLD_NAMES)
    results = next(line for line in readme.splitlines() if line.startswith("| results |"))
    assert "`status`" in results and "`success`" in results and "by keyword" in results
