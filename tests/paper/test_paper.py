"""The paper reproduced: Table 1, the closed forms, Table 2's cases and units, the conclusions."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from arm5_pin import ArmParams, paper
from arm5_pin.cli import main
from arm5_pin.kinematics import dh

RATE = math.radians(paper.JOINT_RATE_DEG_S)  # 20 deg/s in rad/s


@pytest.fixture(scope="module")
def recoveries():
    return paper.recover_cases(starts=24, seed=3)


def test_table1_is_the_default_description() -> None:
    assert np.allclose(paper.table1_dh_table(), ArmParams.default().dh_table, atol=1e-15)
    assert paper.table1_geometry() == dh.PAPER


def test_equations_agree_entry_by_entry() -> None:
    entries = paper.equations(samples=1000, seed=2)
    names = [e.name for e in entries]
    assert names[:12] == [f"m{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3, 4)]
    assert [n.split()[0] for n in names[12:17]] == ["J11", "J12", "J13", "J14", "J15"]
    assert len(entries) == 22
    assert max(e.error for e in entries) < 1e-12


def test_equations_see_a_wrong_length(arm) -> None:
    # The comparison is sharp: the paper's forms with another d5 differ from Pinocchio at once.
    Q = np.random.default_rng(0).uniform(-np.pi, np.pi, (50, 5))
    other = dh.PaperGeometry(d5=0.151)
    assert np.max(np.abs(arm.fk(Q)[:, :3, 3] - dh.paper_fk(Q, other)[:, :3, 3])) > 5e-4


def test_recovered_cases_reproduce_table2_within_printing_precision() -> None:
    pred = paper.table2_model(paper.recovered_cases(), paper.INTERPRETATIONS["rate_number"])
    assert np.all(np.abs(pred - paper.TABLE2_PRINTED) <= paper.PRINT_PRECISION)


def test_pinocchio_reproduces_table2_under_the_established_units(arm) -> None:
    # Linear: Pinocchio's m/s at 20 *rad/s* per joint equals the printed "10^3 mm/s" numbers.
    # Angular: Pinocchio at 20 deg/s per joint, in deg/s / 10^3, equals the printed numbers.
    for q, row in zip(paper.recovered_cases(), paper.TABLE2_PRINTED, strict=True):
        v = arm.velocity(q, np.full(5, paper.JOINT_RATE_DEG_S)).linear
        w = np.degrees(arm.velocity(q, np.full(5, RATE)).angular) / 1e3
        assert np.all(np.abs(v - row[:3]) <= paper.PRINT_PRECISION)
        assert np.all(np.abs(w - row[3:]) <= paper.PRINT_PRECISION)


def test_recovery_finds_one_fitting_branch_per_case_within_limits(recoveries, arm) -> None:
    for k, rec in enumerate(recoveries):
        fitting = [b for b in rec.branches if b.fits]
        assert len(fitting) == 1, f"case {k + 1}"
        best = rec.best
        assert best is fitting[0]
        assert best.within_limits and arm.within_limits(best.q)
        assert np.max(best.residual_ratio) <= 1.0
        assert np.allclose(np.degrees(best.q), paper.RECOVERED_CASES_DEG[k], atol=2e-3)
        assert best.q[4] == pytest.approx(math.pi / 2)
        assert len(rec.branches) >= 2  # the other branches exist ...
        assert all(np.max(b.residual_ratio) > 5 for b in rec.branches if b is not best)  # ... and miss


def test_only_the_unconverted_rate_fits() -> None:
    results = {r.interpretation.key: r for r in paper.weigh_interpretations(starts=12, seed=1)}
    assert results["rate_number"].fits
    assert not results["rad_s"].fits and np.min(results["rad_s"].max_ratio) > 1e3
    # holding joint 5 makes w_z = qd1 = 20 deg/s, printed 0.020 instead of 0.016: 8 print steps off
    assert not results["joint5_held"].fits
    assert np.allclose(results["joint5_held"].max_ratio, 8.0, atol=0.5)


def test_fitted_joint_rate_is_twenty() -> None:
    for q, row in zip(paper.recovered_cases(), paper.TABLE2_PRINTED, strict=True):
        rate, cost = paper.estimate_joint_rate(q, row)
        assert rate == pytest.approx(20.0, abs=0.2)
        assert cost < 1.0


def test_units_table_correct_values() -> None:
    rows = paper.units_table()
    for row in rows:
        # the printed linear numbers are 180/pi times the velocity at 20 deg/s
        assert np.allclose(row.linear_if_not_converted, row.linear * 180 / math.pi, rtol=1e-12)
        assert np.all(np.abs(row.linear_if_not_converted - row.printed[:3]) <= paper.PRINT_PRECISION)
        assert np.all(np.abs(row.angular_deg_s / 1e3 - row.printed[3:]) <= paper.PRINT_PRECISION)
    assert rows[0].linear[2] == pytest.approx(13.178 * math.pi / 180, abs=1e-5)  # 0.230 m/s
    assert np.all([np.linalg.norm(r.linear) < 0.3 for r in rows])  # a 0.46 m arm at 0.35 rad/s


def test_conclusions_hold() -> None:
    claims = paper.conclusions(samples=200, seed=4)
    assert len(claims) == 8
    assert [c.note for c in claims] == [False, True, False, False, True, False, False, False]
    assert all(c.holds for c in claims), [c.claim for c in claims if not c.holds]
    by = {c.claim.split(" (")[0]: c for c in claims}
    assert by["the highest linear velocity is in the z-direction"].value == 4
    angular = by["the angular velocity is highest in the y-direction, the maximum 0.063 x 10^3 deg/s"]
    assert angular.value == 0.063
    for c in claims[5:]:
        assert c.value <= 1e-12
    assert 0.2 < claims[1].value < 0.8  # z dominance is not a property of every configuration
    assert 0.1 < claims[4].value < 0.5  # |v| / |w| (m) at the cases


def test_cli_table2_json(capsys) -> None:
    assert main(["paper", "table2", "--json", "--starts", "12"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [c["best"]["fits"] for c in out["cases"]] == [True] * 4
    assert np.allclose([c["best"]["q_deg"] for c in out["cases"]], paper.RECOVERED_CASES_DEG, atol=2e-3)
    assert [i["key"] for i in out["interpretations"] if i["fits"]] == ["rate_number"]


def test_cli_equations_and_conclusions_write_json(tmp_path, capsys) -> None:
    assert main(["paper", "equations", "--samples", "200", "--out", str(tmp_path)]) == 0
    assert "all entries agree" in capsys.readouterr().out
    data = json.loads((tmp_path / "paper_equations.json").read_text())
    assert data["ok"] and len(data["entries"]) == 22
    assert main(["paper", "conclusions", "--samples", "100"]) == 0
    assert "every claim holds" in capsys.readouterr().out


def test_cli_bad_input(capsys) -> None:
    assert main(["paper", "equations", "--samples", "0"]) == 2
    assert "--samples" in capsys.readouterr().err
