"""Tests of the closed-loop studies: records, seeding, executors (local pool, inline, Dask)."""

from __future__ import annotations

import importlib.util
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from quadrotor_lib.course.robustness import RunRecord, RunSpec, robustness_study, run_study, summarize, sweep

HAS_DASK = importlib.util.find_spec("distributed") is not None
U_MIN, U_MAX = 0.0, 10.0


def short(seeds, **kw):
    return [RunSpec(s, duration=2.0, **kw) for s in seeds]


def test_study_records(plan):
    records = robustness_study(plan, [0, 1], processes=1)
    assert [r.seed for r in records] == [0, 1]
    assert all(isinstance(r, RunRecord) for r in records)
    for r in records:
        assert r.completed and r.finite and r.qp_failures == 0, r
        assert U_MIN - 1e-9 <= r.u_min <= r.u_max <= U_MAX + 1e-9
        assert r.deepest_below_start <= 0.0
        assert 0.0 <= r.deepest_time <= 10.0
        if np.isnan(r.deepest_push_time):  # lowest point before the first push lands
            assert np.isnan(r.deepest_push_vy) and np.isnan(r.deepest_push_attitude)
        else:
            assert r.deepest_push_time <= r.deepest_time
            assert -1.0 <= r.deepest_push_vy <= 1.0 and 0.0 <= r.deepest_push_attitude < 2 * np.pi
    assert records[0].max_tracking_error != records[1].max_tracking_error  # different pushes
    s = summarize(records)
    assert s["runs"] == 2 and s["completion_rate"] == 1.0 and s["all_finite"] is True


def _strip_times(records):
    return [
        {k: v for k, v in r.flat().items() if not k.endswith("solve_time")}
        for r in records
    ]


def test_records_do_not_depend_on_executor_or_chunking(plan):
    specs = short([3, 4, 5, 6, 7])
    inline = run_study(plan, specs, processes=1, chunk_size=5)
    pooled = run_study(plan, specs, processes=2, chunk_size=2)
    with ThreadPoolExecutor(max_workers=2) as pool:
        threaded = run_study(plan, specs[::-1], executor=pool, chunk_size=1)[::-1]
    assert _strip_times(inline) == _strip_times(pooled) == _strip_times(threaded)


def test_sweep_covers_every_combination(plan):
    records = sweep(plan, [0], push_scale=(0.5, 2.0), horizon=(10, 25), processes=1)
    assert [(r.push_scale, r.horizon) for r in records] == [(0.5, 10), (0.5, 25), (2.0, 10), (2.0, 25)]


def test_wrapped_study_matches_the_raw_one(plan):
    raw = run_study(plan, short([2]), processes=1)
    wrapped = run_study(plan, short([2], wrapped=True), processes=1)
    assert wrapped[0].wrapped
    np.testing.assert_allclose(wrapped[0].rotation, raw[0].rotation, atol=1e-6)
    np.testing.assert_allclose(wrapped[0].max_tracking_error, raw[0].max_tracking_error, atol=1e-6)


def test_bad_studies_raise(plan):
    with pytest.raises(ValueError, match="at least one"):
        robustness_study(plan, [], processes=1)
    with pytest.raises(TypeError, match="horizon"):
        run_study(plan, short([0]), horizon=10, processes=1)
    with pytest.raises(TypeError, match="RunSpec"):
        run_study(plan, [0], processes=1)
    with pytest.raises(ValueError, match="chunk_size"):
        run_study(plan, short([0]), chunk_size=0)
    with pytest.raises(ValueError):
        summarize([])
    for executor in ("pool", 4):  # a typo or a worker count is an error naming the argument, not a crash inside
        with pytest.raises(TypeError, match="executor must be a concurrent.futures.Executor"):
            sweep(plan, [0], executor=executor)


@pytest.mark.skipif(not HAS_DASK, reason="dask[distributed] not installed")
def test_dask_cluster_returns_exactly_the_local_records(plan):
    from distributed import Client, LocalCluster

    specs = short([10, 11, 12, 13])
    local = run_study(plan, specs, processes=2, chunk_size=1)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            distributed = run_study(plan, specs, executor=client.get_executor(), chunk_size=1)
    assert _strip_times(distributed) == _strip_times(local)


def test_a_forced_push_replaces_one_draw_and_keeps_the_others(plan):
    from quadrotor_lib.course.mpc import MPCController
    from quadrotor_lib.course.robustness import run_one

    ctrl = MPCController(plan)
    _, free = run_one(ctrl, RunSpec(3, duration=2.0))
    _, forced = run_one(ctrl, RunSpec(3, duration=2.0, forced_push=(1, (1.0, -1.0, 1.0))))
    steps = free.push_steps
    np.testing.assert_array_equal(forced.pushes[steps[1]], [1.0, -1.0, 1.0])
    np.testing.assert_array_equal(forced.pushes[steps[0]], free.pushes[steps[0]])
    np.testing.assert_array_equal(forced.pushes[steps[2:]], free.pushes[steps[2:]])


def test_a_push_phase_moves_the_pushes_and_is_recorded(plan):
    from quadrotor_lib.course.mpc import MPCController
    from quadrotor_lib.course.robustness import run_one

    ctrl = MPCController(plan)
    record, flight = run_one(ctrl, RunSpec(3, duration=2.0, push_phase=12))
    np.testing.assert_array_equal(flight.push_steps, [12, 37])
    assert record.push_phase == 12 and record.flat()["push_phase"] == 12
    _, course = run_one(ctrl, RunSpec(3, duration=2.0))
    np.testing.assert_array_equal(course.push_steps, [0, 25])
    np.testing.assert_array_equal(flight.pushes[flight.push_steps], course.pushes[course.push_steps])  # same draws


def test_a_sweep_over_qp_failure_rates_injects_faults_reproducibly(plan):
    records = sweep(plan, [0], qp_failure_rate=(0.0, 0.2), processes=1, duration=2.0)
    clean, faulty = records
    assert clean.faults is None and clean.qp_failures == 0
    assert faulty.faults["injected"] > 0 and faulty.qp_failures == faulty.faults["injected"]
    again = sweep(plan, [0], qp_failure_rate=0.2, processes=1, duration=2.0)[0]
    assert again.faults == faulty.faults and again.flat()["u_max"] == faulty.flat()["u_max"]
    with pytest.raises(ValueError, match="qp_failure_rate"):
        sweep(plan, [0], qp_failure_rate=1.5, processes=1)


def _squares(offset: int, chunk: tuple[int, ...]) -> list[int]:
    return [offset + k * k for k in chunk]


def test_map_chunks_maps_any_task_in_order():
    from functools import partial

    from quadrotor_lib.engine.parallel import map_chunks

    items = range(23)
    expected = [100 + k * k for k in items]
    assert map_chunks(partial(_squares, 100), items, processes=1, chunk_size=4) == expected
    with ThreadPoolExecutor(3) as pool:
        assert map_chunks(partial(_squares, 100), items, executor=pool, chunk_size=5) == expected


def test_plan_checks_what_it_is_given(plan):
    from quadrotor_lib import MPCController, Plan

    p = Plan.of(plan)
    assert p.states.shape == (251, 6) and p.controls.shape == (250, 2) and p.dt == 0.04
    assert Plan.of((p.states, p.controls)).states is not p.states  # a checked copy
    with pytest.raises(TypeError, match="plan must be a Plan"):
        Plan.of("plan")
    with pytest.raises(ValueError, match="controls"):
        Plan.of((p.states, p.controls[:-1]))
    with pytest.raises(ValueError, match="controls"):  # built directly, a Plan checks itself too
        Plan(p.states, p.controls[:-1], 0.04)
    with pytest.raises(ValueError, match="Plan.dt"):
        Plan(p.states, p.controls, 0.0)
    with pytest.raises(ValueError, match="sampled every"):
        MPCController(Plan(p.states, p.controls, 0.02))
