"""The plans and closed loops do not depend on which SIMD or BLAS kernels the CPU selects.

Each case runs in a subprocess with NumPy's runtime dispatch switched off (``NPY_DISABLE_CPU_FEATURES``:
every dispatched feature this CPU has, so NumPy runs its baseline kernels) or OpenBLAS held to another
core type (``OPENBLAS_CORETYPE``), and must give bit for bit the states and controls of the run as the
machine sets it up: the Part-1 plan, the Bonus plan and a short Bonus closed loop under pushes (which
runs the interior-point method and the LQR terminal weight). On a CPU without dispatched features the
first variant is the default one; the second changes OpenBLAS's kernels on any x86-64.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import numpy as np
import pytest

SCRIPT = """
import hashlib, numpy as np, quadrotor_lib as ql
digest = hashlib.sha256()
plan = ql.solve_looping()
bonus = ql.solve_looping(min_altitude=0.0)
flight = ql.fly(np.zeros(6), ql.MPCController(bonus, min_altitude=0.0), 60, pushes=ql.PushModel.course(), seed=3)
for a in (plan.states, plan.controls, bonus.states, bonus.controls, flight.states, flight.controls):
    digest.update(np.ascontiguousarray(a).tobytes())
print(digest.hexdigest())
"""


def _run(**env) -> str:
    proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=600,
                          env={**os.environ, **env})
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout.strip()


def _dispatched_features() -> str:
    from numpy._core import _multiarray_umath as umath

    return " ".join(f for f in umath.__cpu_dispatch__ if umath.__cpu_features__.get(f))


@pytest.fixture(scope="module")
def reference() -> str:
    return _run()


def test_numpy_baseline_kernels_give_the_same_runs(reference):
    features = _dispatched_features()
    if not features:
        pytest.skip("NumPy dispatches no kernel beyond its baseline on this CPU")
    assert _run(NPY_DISABLE_CPU_FEATURES=features) == reference


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="OpenBLAS core types of x86-64")
@pytest.mark.parametrize("core", ["Prescott", "SkylakeX"])
def test_other_openblas_kernels_give_the_same_runs(reference, core):
    if np.show_config(mode="dicts")["Build Dependencies"]["blas"]["name"] != "scipy-openblas":
        pytest.skip("NumPy is not built on OpenBLAS")
    if os.environ.get("OPENBLAS_CORETYPE", "").lower() == core.lower():
        core = "Sandybridge"
    assert _run(OPENBLAS_CORETYPE=core) == reference
