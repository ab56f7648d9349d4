"""Without numba the dynamics give the same answers and the same typed errors (plain Python checks)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from arm5_pin import Arm

_SCRIPT = """
import json, sys
sys.modules["numba"] = None          # makes `import numba` fail
import numpy as np
from arm5_pin import Arm, ConfigurationError, _numba
assert not _numba.ENABLED
arm = Arm.default()
rng = np.random.default_rng(7)
q, v, a = arm.random_configuration(rng=rng), rng.normal(size=5), rng.normal(size=5)
out = {
    "g": arm.gravity_torque(q).tolist(),
    "M": arm.mass_matrix(q).tolist(),
    "tau": arm.inverse_dynamics(q, v, a).tolist(),
    "qdd": arm.forward_dynamics(q, v, a).tolist(),
    "g_twice": arm.gravity_torque(q).tolist(),
    "errors": [],
}
for i in range(5):
    bad = q.copy()
    bad[i] = np.nan
    for f, args in ((arm.gravity_torque, (bad,)), (arm.mass_matrix, (bad,)),
                    (arm.inverse_dynamics, (q, bad, a)), (arm.forward_dynamics, (q, v, bad))):
        try:
            f(*args)
            out["errors"].append(None)
        except ConfigurationError as e:
            out["errors"].append(e.field)
print(json.dumps(out))
"""


def test_fallback_matches_compiled() -> None:
    src = str(Path(__file__).resolve().parents[2] / "src")
    env = dict(os.environ, PYTHONPATH=src + os.pathsep + os.environ.get("PYTHONPATH", ""))
    res = subprocess.run([sys.executable, "-c", _SCRIPT], capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout.strip().splitlines()[-1])
    arm = Arm.default()
    rng = np.random.default_rng(7)
    q, v, a = arm.random_configuration(rng=rng), rng.normal(size=5), rng.normal(size=5)
    np.testing.assert_allclose(out["g"], arm.gravity_torque(q), atol=1e-12)
    np.testing.assert_allclose(out["g_twice"], out["g"], atol=1e-12)  # first call: the batched way
    np.testing.assert_allclose(out["M"], arm.mass_matrix(q), atol=1e-12)
    np.testing.assert_allclose(out["tau"], arm.inverse_dynamics(q, v, a), atol=1e-12)
    np.testing.assert_allclose(out["qdd"], arm.forward_dynamics(q, v, a), atol=1e-9)
    assert out["errors"] == ["q", "q", "qd", "tau"] * 5
