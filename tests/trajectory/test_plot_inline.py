"""``traj.plot()`` shows its figure in Jupyter, and never touches the user's matplotlib backend."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from arm5_pin.trajectory import plan_move

SRC = str(Path(__file__).resolve().parents[2] / "src")
PNG = b"\x89PNG\r\n\x1a\n"


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.pop("MPLBACKEND", None)
    return env


def test_plot_returns_a_figure_that_ipython_displays_as_png():
    from IPython.core.formatters import DisplayFormatter

    fig = plan_move(np.zeros(3), np.ones(3), duration=1.0).plot()
    assert isinstance(fig, Figure)
    data, _ = DisplayFormatter().format(fig)
    assert data["image/png"][:8] == PNG
    assert fig._repr_png_()[:8] == PNG
    assert pickle.loads(pickle.dumps(fig)).axes[0].get_ylabel() == "angle (rad)"


def test_plot_neither_imports_pyplot_nor_switches_the_backend():
    code = (
        "import sys, matplotlib, numpy as np\n"
        "matplotlib.use('svg')\n"  # the user's choice
        "from arm5_pin.trajectory import plan_move\n"
        "fig = plan_move(np.zeros(4), np.ones(4), duration=1.0).plot()\n"
        "print(dict.__getitem__(matplotlib.rcParams, 'backend'), 'matplotlib.pyplot' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["svg", "False"]


@pytest.mark.slow
def test_plot_shows_inline_in_a_notebook(execute_cells):
    """In a real kernel, with and without pyplot loaded: one PNG per plot, not '<Figure size ...>'."""
    nb = execute_cells(
        "import numpy as np\nfrom arm5_pin.trajectory import plan_move\n"
        "traj = plan_move(np.zeros(5), np.ones(5), duration=1.0)\ntraj.plot()",
        "%matplotlib inline\nimport matplotlib.pyplot as plt\ntraj.plot(deg=True)",
        "import matplotlib\nprint(matplotlib.get_backend())",
    )
    for cell in nb.cells[:2]:
        images = [o for o in cell.outputs if "image/png" in o.get("data", {})]
        assert len(images) == 1, cell.outputs
    assert "inline" in nb.cells[2].outputs[0]["text"]
