"""Loading cached kernels without numba's compiler registries (``_jit._MachineCodeCache``).

Each case runs in fresh processes sharing one numba cache folder: the first process fills the
cache (or finds it filled), the later ones load machine code from it. Checked against numba's own
way of loading (``SCARA_NUMBA_FAST_LOAD=0``): the same numbers, bit for bit; the compiler's
registries (``numba.np.arraymath``, which pulls in ``scipy.linalg``) are not imported when only
cached kernels run; a function compiled afterwards in the same process still gets them (numba
refreshes its contexts before every compile) and computes what NumPy computes.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from scara_control._jit import JIT_ENABLED

pytestmark = pytest.mark.skipif(not JIT_ENABLED, reason="kernels run interpreted (SCARA_DISABLE_JIT)")

RUN = textwrap.dedent("""
    import hashlib, json, sys
    import numpy as np
    from scara_control import FuzzySMC, RigidBodyDynamics, Robot, simulate, thesis_reference
    plant = RigidBodyDynamics(Robot.thesis())
    r = simulate(plant, FuzzySMC.thesis(plant), thesis_reference(), 0.05)
    digest = hashlib.sha256(b"".join(np.ascontiguousarray(a).tobytes() for a in (r.t, r.q, r.qd, r.u))).hexdigest()
    registries_before = "numba.np.arraymath" in sys.modules

    import numba  # a new function, compiled here: needs the registries numba imports before compiling
    @numba.njit
    def solve_sorted(a, b):
        return np.sort(np.linalg.solve(a, b))
    a = np.array([[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]])
    b = np.array([1.0, -2.0, 0.5])
    new_ok = bool(np.allclose(solve_sorted(a, b), np.sort(np.linalg.solve(a, b)), rtol=1e-12, atol=0))
    print(json.dumps({"ok": bool(r.ok), "digest": digest, "registries_before": registries_before,
                      "new_ok": new_ok}))
    """)


def run(fast: bool, env: dict[str, str]) -> dict:
    proc = subprocess.run([sys.executable, "-c", RUN], capture_output=True, text=True,
                          env={**env, "SCARA_NUMBA_FAST_LOAD": "1" if fast else "0"})
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_cached_kernels_load_without_the_compiler_registries_and_give_the_same_numbers():
    env = dict(os.environ)
    run(True, env)  # fills the cache if this checkout's kernels are not compiled yet
    fast = run(True, env)
    numba_way = run(False, env)
    assert fast["ok"] and numba_way["ok"]
    assert fast["digest"] == numba_way["digest"]
    assert not fast["registries_before"], "a cached kernel's load imported numba's lowering registries"
    assert numba_way["registries_before"]  # what the fast load saves: numba imports them before loading
    assert fast["new_ok"] and numba_way["new_ok"]
