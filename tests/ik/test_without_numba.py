"""Without numba the IK runs as plain Python/numpy and gives the same answers."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from arm5_pin import Arm
from arm5_pin.ik import closed_form_solver, solve_ik

_SCRIPT = """
import json, sys
sys.modules["numba"] = None          # makes `import numba` fail
import numpy as np
from arm5_pin import Arm
from arm5_pin import _numba
from arm5_pin.ik import solve_ik, closed_form_solver
assert not _numba.ENABLED
arm = Arm.default()
Q = arm.random_configuration(40, rng=99)
T = arm.fk(Q)
out = {"dls": [], "cf": [], "batch": None}
for Tk in T:
    r = solve_ik(arm, Tk, closed_form=False)
    out["dls"].append([r.success, r.q.tolist(), r.iterations])
    out["cf"].append(closed_form_solver(arm).solve_pose(Tk).tolist())
qb, valid = closed_form_solver(arm).solve_pose_batch(T)
out["batch"] = [np.nan_to_num(qb, nan=9.0).tolist(), valid.tolist()]
print(json.dumps(out))
"""


def test_fallback_matches_compiled(arm: Arm) -> None:
    src = str(Path(__file__).resolve().parents[2] / "src")
    env = dict(os.environ, PYTHONPATH=src + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-c", _SCRIPT], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    Q = arm.random_configuration(40, rng=99)
    T = arm.fk(Q)
    cf = closed_form_solver(arm)
    for k, Tk in enumerate(T):
        r = solve_ik(arm, Tk, closed_form=False)
        ok, q, its = out["dls"][k]
        assert ok and r.success
        assert np.allclose(q, r.q, atol=1e-6) and abs(its - r.iterations) <= 1
        assert np.allclose(out["cf"][k], cf.solve_pose(Tk), atol=1e-12)
    qb, valid = cf.solve_pose_batch(T)
    assert np.array_equal(np.array(out["batch"][1]), valid)
    assert np.allclose(np.array(out["batch"][0]), np.nan_to_num(qb, nan=9.0), atol=1e-9)
