"""Shared fixtures and the hypothesis profile of the test suite."""

from __future__ import annotations

import contextlib
import fcntl
import importlib.util
import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from arm5_pin import Arm

# The arms with other joint counts of tests/ik/dh_arms.py (tests are no package: loaded by path).
_spec = importlib.util.spec_from_file_location("dh_arms", Path(__file__).with_name("ik") / "dh_arms.py")
dh_arms = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(dh_arms)

# The Feetech tests' loopback bus and SO-101 description (tests/feetech/loopback.py), by path:
# any folder's tests take them with `from feetech_loopback import ...`.
_spec = importlib.util.spec_from_file_location("feetech_loopback", Path(__file__).with_name("feetech") / "loopback.py")
feetech_loopback = importlib.util.module_from_spec(_spec)
sys.modules["feetech_loopback"] = feetech_loopback
_spec.loader.exec_module(feetech_loopback)

# Deterministic runs: the same examples on every machine and every run.
settings.register_profile(
    "arm5", derandomize=True, deadline=None, print_blob=True, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("arm5")


@pytest.fixture(scope="session")
def arm() -> Arm:
    """The paper's arm (shared; tests must not modify it)."""
    return Arm.default()


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded random generator, fresh for every test."""
    return np.random.default_rng(12345)


@pytest.fixture(scope="session", params=sorted(dh_arms.DH_ARMS), ids=lambda n: f"{n}dof")
def other_arm(request: pytest.FixtureRequest) -> Arm:
    """Each arm of ``dh_arms.DH_ARMS`` in turn (3, 4, 6 and 7 joints)."""
    return dh_arms.dh_arm(request.param)


@pytest.fixture(scope="session")
def arms() -> dict[int, Arm]:
    """The arms of ``dh_arms.DH_ARMS`` by joint count."""
    return {n: dh_arms.dh_arm(n) for n in dh_arms.DH_ARMS}


@pytest.fixture(scope="module")
def chromium(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Callable[..., object]]:
    """Opens headless chromium contexts (Debian's chromium, driven by Playwright) for a module.

    ``chromium(width, height)`` launches the system chromium with a fresh profile and a viewport
    of that size (no size: Playwright's default) and returns its browser context; every context
    is closed at the end of the module. A missing chromium is an error (``find_chromium``).
    """
    from playwright.sync_api import sync_playwright

    from arm5_pin.viz import browser_args, find_chromium

    with sync_playwright() as p, contextlib.ExitStack() as opened:

        def launch(width: int | None = None, height: int | None = None):
            size = {} if width is None else {"viewport": {"width": width, "height": height}}
            context = p.chromium.launch_persistent_context(
                str(tmp_path_factory.mktemp("chromium-profile")),
                executable_path=find_chromium(),
                headless=True,
                args=browser_args(),
                **size,
            )
            opened.callback(context.close)
            return context

        yield launch


@pytest.fixture(scope="session")
def built_wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """This tree's wheel, built once per test run by ``pip wheel --no-deps`` (without PYTHONPATH).

    The build runs in the tree (setuptools' ``build/`` and ``*.egg-info``), so two builds at once
    would trample each other: the processes of a parallel run (pytest-xdist) share one wheel,
    built under a file lock in the run's temporary folder.
    """
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent  # the run's folder, shared by its workers
    wheels = base / "arm5-wheel"
    with open(base / "arm5-wheel.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (wheels / ".complete").is_file():
            env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
            root = Path(__file__).resolve().parents[1]
            proc = subprocess.run(
                [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels), str(root)],
                capture_output=True,
                text=True,
                env=env,
                timeout=600,
            )
            assert proc.returncode == 0, proc.stdout + proc.stderr
            (wheels / ".complete").touch()
    (wheel,) = wheels.glob("arm5_pin-*.whl")
    return wheel


@pytest.fixture
def execute_cells(tmp_path, monkeypatch) -> Callable[..., object]:
    """``execute_cells(*sources)`` runs code cells in a real Jupyter kernel (in ``tmp_path``) that
    imports this tree's ``arm5_pin``, and returns the executed notebook."""
    import nbformat
    from nbclient import NotebookClient

    src = str(Path(__file__).resolve().parents[1] / "src")
    old = os.environ.get("PYTHONPATH")
    monkeypatch.setenv("PYTHONPATH", src + (os.pathsep + old if old else ""))

    def run(*sources: str) -> object:
        nb = nbformat.v4.new_notebook()
        nb.cells = [nbformat.v4.new_code_cell(s) for s in sources]
        NotebookClient(
            nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
        ).execute()
        return nb

    return run
