"""The paper's Figure 4: the cubic's acceleration jumps, measured, and the quintic without them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from arm5_pin.cli import main
from arm5_pin.paper import recovered_cases
from arm5_pin.paper.figure4 import DURATION, figure4, plot_figure4


def test_cubic_jumps_are_6_dq_over_tf2_and_the_quintic_has_none() -> None:
    cases = figure4()
    assert [c.case for c in cases] == [1, 2, 3, 4]
    for c, qf in zip(cases, recovered_cases(), strict=True):
        np.testing.assert_allclose(c.qf, qf)
        dq = qf - c.q0
        np.testing.assert_allclose(c.expected_cubic_jump, 6 * dq / DURATION**2)
        np.testing.assert_allclose(c.cubic_metrics.start_acceleration_jump, 6 * dq / DURATION**2, atol=1e-12)
        np.testing.assert_allclose(c.cubic_metrics.end_acceleration_jump, 6 * dq / DURATION**2, atol=1e-12)
        assert np.abs(c.quintic_metrics.max_acceleration_jump).max() < 1e-12
        # the price: the quintic's peak velocity is 15/8 dq/tf against the cubic's 3/2 dq/tf
        np.testing.assert_allclose(c.cubic_metrics.peak_velocity, 1.5 * np.abs(dq) / DURATION, atol=1e-9)
        np.testing.assert_allclose(c.quintic_metrics.peak_velocity, 15 / 8 * np.abs(dq) / DURATION, atol=1e-9)
        # joint 5 stays at 90 deg: zero velocity and acceleration, as the paper notes
        assert c.cubic_metrics.peak_velocity[4] == 0 and c.cubic_metrics.peak_acceleration[4] == 0


def test_plots_are_written(tmp_path: Path) -> None:
    paths = plot_figure4(figure4(duration=2.0), tmp_path)
    assert len(paths) == 8
    for p in paths:
        assert p.stat().st_size > 10_000 and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["paper", "figure4", "--duration", "4", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["duration_s"] == 4 and len(data["rows"]) == 20
    for r in data["rows"]:
        assert r["cubic_start_jump_deg_s2"] == pytest.approx(r["expected_6dq_over_tf2_deg_s2"], abs=1e-9)
        assert abs(r["quintic_max_jump_deg_s2"]) < 1e-9
    assert main(["paper", "figure4", "--duration", "0"]) == 2
    assert "--duration: must be > 0 s" in capsys.readouterr().err
