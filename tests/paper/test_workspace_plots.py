"""The workspace plots leave the caller's matplotlib alone: the backend is not switched (it was
set to Agg, which broke inline plots for the rest of a notebook) and no pyplot figure stays open;
the figures themselves are returned for a notebook to show."""

from __future__ import annotations

import io
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from arm5_pin.kinematics.workspace import plot_workspace, sample_workspace, workspace_figures

ROOT = Path(__file__).parents[2]


@pytest.fixture(scope="module")
def ws():
    return sample_workspace(samples=5_000, seed=0)


def test_the_backend_is_unchanged_after_plotting(tmp_path: Path) -> None:
    """In a fresh interpreter whose backend is 'svg' (not Agg), plotting keeps it 'svg'."""
    code = textwrap.dedent(
        f"""
        import matplotlib
        matplotlib.use("svg")
        import matplotlib.pyplot as plt
        from arm5_pin.kinematics.workspace import plot_workspace, sample_workspace, workspace_figures
        ws = sample_workspace(samples=2_000, seed=0)
        paths = plot_workspace(ws, {str(tmp_path)!r}, max_points=1_000)
        figures = workspace_figures(ws, max_points=1_000)
        print(matplotlib.get_backend(), plt.get_fignums(), [p.name for p in paths])
        """
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
    )
    assert done.stdout.strip() == "svg [] ['workspace_side.png', 'workspace_top.png']", done.stderr


def test_figures_are_returned_and_render(ws) -> None:
    from matplotlib.figure import Figure

    figures = workspace_figures(ws, max_points=2_000)
    assert list(figures) == ["side", "top"]
    for fig in figures.values():
        assert isinstance(fig, Figure)
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        assert buf.getvalue()[:8] == b"\x89PNG\r\n\x1a\n"
        assert fig.axes[0].get_xlabel() in ("distance in the arm's plane r (m)", "x (m)")


def test_plot_workspace_writes_both_views(ws, tmp_path: Path) -> None:
    paths = plot_workspace(ws, tmp_path / "new" / "folder", max_points=2_000, prefix="ws")
    assert [p.name for p in paths] == ["ws_side.png", "ws_top.png"]
    assert all(p.read_bytes()[:4] == b"\x89PNG" for p in paths)


def test_the_figures_show_inline_in_jupyter(ws) -> None:
    """IPython's display machinery (as in a notebook without `%matplotlib inline`) finds a PNG."""
    from IPython.core.interactiveshell import InteractiveShell

    data, _ = InteractiveShell.instance().display_formatter.format(workspace_figures(ws, max_points=500)["side"])
    assert data["image/png"][:4] == b"\x89PNG"
