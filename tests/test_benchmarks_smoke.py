"""Smoke test of the Part-1 benchmark script (``--quick``: tiny repetitions, temporary output).

It checks that the benchmark still runs and that its reference solvers agree with ours; it
makes no timing assertion (speed is measured by ``make benchmark``, not by the tests).
"""

import sys
from pathlib import Path

import pytest

pytest.importorskip("casadi")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))


def test_bench_sqp_quick(tmp_path):
    import bench_sqp

    bench_sqp.main(["--quick", "--output-dir", str(tmp_path)])
    assert (tmp_path / "sqp_benchmark.md").exists()
    assert (tmp_path / "sqp_macros.tex").read_text().count("\\newcommand") > 5
