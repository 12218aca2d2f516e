"""Smoke tests of the benchmark scripts (``--quick``: tiny repetitions, temporary output).

It checks that the benchmark still runs and that its reference solvers agree with ours; it
makes no timing assertion (speed is measured by ``make benchmark``, not by the tests).
"""

import pytest

pytest.importorskip("casadi")


def test_bench_sqp_quick(tmp_path):
    import bench_sqp

    bench_sqp.main(["--quick", "--output-dir", str(tmp_path)])
    assert (tmp_path / "sqp_benchmark.md").exists()
    assert (tmp_path / "sqp_macros.tex").read_text().count("\\newcommand") > 5


def test_bench_robustness_quick(tmp_path):
    import bench_robustness

    out = bench_robustness.main(["--quick", "--output-dir", str(tmp_path), "--processes", "1"])
    assert (tmp_path / "robustness.md").exists() and (tmp_path / "robustness_sweep.pdf").exists()
    rows = {r["study"]: r for r in out["rows"]}
    assert rows["part2"]["max_du_wrapped_N"] <= 1e-6  # the wrapped angle changes nothing
    assert rows["bonus"]["min_altitude_m"] >= -1e-6
    assert {(r["push_scale"], r["horizon"]) for r in out["sweep"]} >= {(2.5, 50), (1.0, 10)}
    assert (tmp_path / "robustness_excursions.pdf").exists()
    macros = (tmp_path / "robustness_macros.tex").read_text()
    assert "StudyHardestWorstLeastDrop" in macros and "StudyHardestSettled" in macros


def test_bench_excursions_quick(tmp_path):
    import bench_excursions

    out = bench_excursions.main(["--quick", "--output-dir", str(tmp_path)])
    keys, scales, first = bench_excursions.UNSEEN
    heavy_keys, heavy_scales, mass = bench_excursions.HEAVY
    assert sorted((r["variant"], r["push_scale"], r["first_seed"], r["mass_kg"]) for r in out["rows"]) == sorted(
        [(key, s, 0, 0.5) for key, _, _ in bench_excursions.VARIANTS for s in bench_excursions.SCALES]
        + [(key, s, first, 0.5) for key in keys for s in scales] + [(key, s, 0, mass) for key in heavy_keys
                                                                      for s in heavy_scales])
    assert all(r["runs"] == 2 and r["worst_deepest_m"] <= r["median_deepest_m"] for r in out["rows"])
    macros = (tmp_path / "excursion_macros.tex").read_text()
    assert "ExcFloorHardWorstDeepest" in macros and "ExcUnseenTrackingHardWorstDeepest" in macros
    assert "ExcHeavyDefaultHardWorstDeepest" in macros
    assert (tmp_path / "excursion_variants.tex").exists()
