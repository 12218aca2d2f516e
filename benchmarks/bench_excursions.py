#!/usr/bin/env python
"""Can the controller reduce the deep excursions under hard pushes? Part-2 MPC variants at push scale 2.5.

Run from the repository root::

    python benchmarks/bench_excursions.py            # full run -> benchmarks/results/excursion_variants*
    python benchmarks/bench_excursions.py --quick    # smoke run (2 seeds) -> a temporary folder

Each variant of the Part-2 controller flies seeds 0..``--seeds``-1 with the course pushes scaled
by 2.5 and by 1 (the course), from the origin, on the same plan (``solve_looping()``): the
library default (RTI, :math:`N = 50`, with its recovery mode: attitude-first weights while the
position error exceeds 0.5 m), the same controller with the tracking weights at every step
(``recovery_mode=None``, the default before the recovery mode), and variants of the latter: a
longer horizon (:math:`N = 100`: more room to plan a recovery), attitude-first weights at every
step (:math:`\\theta, \\omega` weighted 5 times more), a thrust penalty 10 times larger (less
bang-bang), and a soft altitude floor 0.1 m below the start with a moderate penalty (it prices
altitude without overriding the attitude, unlike the Bonus's exact penalty). A change that pays
at 2.5 must not cost at the course scale: both are reported, with the same seeds for every
variant. The recovery mode's thresholds were chosen on seeds 0..149, so the default and the
tracking-only controller also fly 150 *unseen* seeds (1000..1149) at 2.5 and at 2, and the same
seeds on a heavier vehicle (m = 0.6 kg, its own plan) at 2.5 and at 1.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import bench_common as bc  # before NumPy: pins the BLAS threads, sets sys.path
import numpy as np

from quadrotor_lib.course.looping import solve_looping
from quadrotor_lib.course.model import QuadrotorParams
from quadrotor_lib.course.mpc import MPCWeights
from quadrotor_lib.course.robustness import RunSpec, run_study, summarize

DEFAULT_Q = MPCWeights().q
VARIANTS = (
    ("default", "library default (RTI, N = 50, recovery mode)", {}),
    ("tracking", "tracking weights only (no recovery mode)", {"recovery_mode": None}),
    ("horizon100", "no recovery mode, N = 100", {"horizon": 100, "recovery_mode": None}),
    ("attitude", "no recovery mode, attitude weights x5",
     {"weights": MPCWeights(q=DEFAULT_Q[:4] + tuple(5 * w for w in DEFAULT_Q[4:])), "recovery_mode": None}),
    ("thrust", "no recovery mode, thrust weight x10",
     {"weights": MPCWeights(r=tuple(10 * w for w in MPCWeights().r)), "recovery_mode": None}),
    ("floor", "no recovery mode, soft floor -0.1 m, penalty 1e3",
     {"min_altitude": -0.1, "slack_penalty": 1e3, "recovery_mode": None}),
)
SCALES = (2.5, 1.0)
TEX_NAMES = {  # the report's names of the variants
    "default": "Library default (recovery mode)", "tracking": "Tracking weights only",
    "horizon100": "Tracking only, $N=100$", "attitude": "Tracking only, attitude weights $\\times5$",
    "thrust": "Tracking only, thrust weight $\\times10$",
    "floor": "Tracking only, soft floor $-0.1$\\,m, $\\rho=10^3$",
}
# seeds the recovery mode was not tuned on: (variants, push scales, first seed)
UNSEEN = (("default", "tracking"), (2.5, 2.0), 1000)
# another vehicle (heavier: less thrust headroom), same seeds: (variants, push scales, mass in kg)
HEAVY = (("default", "tracking"), (2.5, 1.0), 0.6)
SCALE_WORDS = {2.5: "Hard", 2.0: "Two", 1.0: "Course"}  # in the macro names
MACRO_KEYS = {"default": "Default", "tracking": "Tracking", "horizon100": "HorizonHundred", "attitude": "Attitude",
              "thrust": "Thrust", "floor": "Floor"}


def _row(key: str, label: str, scale: float, first: int, mass: float, records) -> dict:
    s = summarize(records)
    deepest = np.array([r.deepest_below_start for r in records])
    final = np.array([r.final_position_error for r in records])
    return {
        "variant": key, "label": label, "push_scale": scale, "first_seed": first, "mass_kg": mass, "runs": s["runs"],
        "completed_pct": 100 * s["completion_rate"], "settled_pct": 100 * s["settled_rate"],
        "median_deepest_m": float(np.median(deepest)), "p90_deepest_m": float(np.percentile(deepest, 10)),
        "worst_deepest_m": float(deepest.min()), "median_final_error_m": float(np.median(final)),
        "max_final_error_m": float(final.max()), "mean_rms_tracking_m": s["mean_rms_tracking_error"],
        "recovery_steps_per_run": float(np.mean([r.recovery_steps for r in records])),
    }


def _groups(seeds: int) -> list[tuple[str, str, int, QuadrotorParams, tuple[str, ...], tuple[float, ...]]]:
    """The blocks of runs, one source for the runs, the table and the macros: (macro prefix, label suffix,
    first seed, vehicle, variants, push scales)."""
    course = QuadrotorParams()
    keys, scales, first = UNSEEN
    heavy_keys, heavy_scales, mass = HEAVY
    return [
        ("Exc", "", 0, course, tuple(key for key, _, _ in VARIANTS), SCALES),
        ("ExcUnseen", f", seeds {first}..{first + seeds - 1}", first, course, keys, scales),
        ("ExcHeavy", f", m = {mass:g} kg", 0, replace(course, mass=mass), heavy_keys, heavy_scales),
    ]


def run(seeds: int, pool) -> list[dict]:
    rows = []
    plans = {}
    for _, _, first, params, keys, scales in _groups(seeds):
        if params not in plans:
            plan = solve_looping(params)
            plans[params] = (plan.states, plan.controls)
        for key, label, kwargs in VARIANTS:
            if key not in keys:
                continue
            kwargs = dict(kwargs)
            horizon = kwargs.pop("horizon", 50)
            for scale in scales:
                print(f"{label}, m = {params.mass:g} kg, push scale {scale:g}, seeds {first}..{first + seeds - 1} ...",
                      flush=True)
                specs = [RunSpec(s, push_scale=scale, horizon=horizon) for s in range(first, first + seeds)]
                records = run_study(plans[params], specs, executor=pool, params=params, **kwargs)
                rows.append(_row(key, label, scale, first, params.mass, records))
    return rows


def _seed_span(r: dict) -> str:
    first = int(r["first_seed"])
    return f"{first}..{first + int(r['runs']) - 1}"


def _g(x) -> str:
    return f"{x:g}"


EXCURSION_TABLE = bc.Table(
    [bc.Column("variant", "label", text=str, tex=None),
     bc.Column("variant (LaTeX)", lambda r: r.get("tex_label", ""), text=None, tex=str),
     bc.Column("mass [kg]", "mass_kg", text=_g, tex=None), bc.Column("push scale", "push_scale", text=_g, tex=_g),
     bc.Column("seeds", _seed_span, text=str, tex=None), bc.Column("loop completed [%]", "completed_pct", tex=None)]
    + [bc.Column(h, k, tex=None if k in ("settled_pct", "mean_rms_tracking_m", "recovery_steps_per_run")
                 else bc.tex_num)
       for h, k in (("settled [%]", "settled_pct"), ("median deepest [m]", "median_deepest_m"),
                    ("10 % deepest [m]", "p90_deepest_m"), ("worst deepest [m]", "worst_deepest_m"),
                    ("median final error [m]", "median_final_error_m"), ("max final error [m]", "max_final_error_m"),
                    ("mean RMS tracking [m]", "mean_rms_tracking_m"),
                    ("recovery steps per run", "recovery_steps_per_run"))]
    + [bc.Column("settled (LaTeX)", "settled_pct", text=None)],
    tex_header=[["Variant", "Push", "\\multicolumn{3}{c}{Lowest $p_y$ [m]}",
                 "\\multicolumn{2}{c}{Final error [m]}", "Settled"],
                ["", "scale", "median", "10\\,\\%", "worst", "median", "max", "[\\%]"]],
    tabcolsep="4pt",
)


def write_outputs(out: Path, rows: list[dict], seeds: int, machine: str, wall: float) -> dict[str, str]:
    """The CSV, markdown and LaTeX tables and the report's macros (plain numbers, for ``\\qty``)."""
    bc.write_csv(out / "excursion_variants.csv", rows, list(rows[0]))

    first, mass, course_mass = UNSEEN[2], HEAVY[2], QuadrotorParams().mass
    md = ["# Part-2 MPC variants under hard pushes", "",
          f"Seeds 0..{seeds - 1}, pushes uniform in [-s, s] (s = 2.5 and the course's 1), from the origin, "
          "plan `solve_looping()`; the last rows fly the library default and the tracking-only controller on "
          f"seeds {first}..{first + seeds - 1}, which the recovery mode was not tuned on, and a heavier vehicle "
          f"(m = {mass:g} kg instead of {course_mass:g} kg: less thrust headroom; its own plan) on seeds "
          f"0..{seeds - 1}. "
          "*Deepest*: lowest altitude p_y over the run (the start is at p_y = 0); *10 % deepest*: the 10th "
          "percentile (one run in ten goes deeper); *final "
          "error*: distance to the start at t = 10 s.", "",
          EXCURSION_TABLE.markdown(rows), "",
          f"Wall time {wall:.0f} s.", "", "## Machine", "", machine, ""]
    (out / "excursion_variants.md").write_text("\n".join(md))
    by = {(r["variant"], r["push_scale"], int(r["first_seed"]), float(r["mass_kg"])): r for r in rows}

    def tex_label(key: str, suffix: str) -> str:
        suffix = suffix.replace("..", "--").replace("m = ", "$m=").replace(" kg", "$\\,kg")
        return TEX_NAMES[key] + suffix

    groups = [[{**by[key, scale, first_seed, params.mass], "tex_label": tex_label(key, suffix) if scale == scales[0]
                else ""} for scale in scales]
              for _, suffix, first_seed, params, keys, scales in _groups(seeds)
              for key, _, _ in VARIANTS if key in keys]
    comment = f"Generated by benchmarks/bench_excursions.py, seeds 0..{seeds - 1} and {first}..{first + seeds - 1}."
    tex = replace(EXCURSION_TABLE, comment=comment).tabular(groups)
    (out / "excursion_variants.tex").write_text(tex)
    macros = {"ExcursionSeeds": str(seeds), "ExcursionLast": str(seeds - 1), "ExcursionUnseenFirst": str(first),
              "ExcursionUnseenLast": str(first + seeds - 1)}

    def put(prefix, r):  # bc.fmt: the precision of the table
        macros[f"{prefix}MedianDeepest"] = bc.fmt(r['median_deepest_m'])
        macros[f"{prefix}TenthDeepest"] = bc.fmt(r['p90_deepest_m'])
        macros[f"{prefix}WorstDeepest"] = bc.fmt(r['worst_deepest_m'])
        macros[f"{prefix}MedianFinal"] = bc.fmt(r['median_final_error_m'])
        macros[f"{prefix}MaxFinal"] = bc.fmt(r['max_final_error_m'])
        macros[f"{prefix}Settled"] = f"{r['settled_pct']:.1f}"
        macros[f"{prefix}Completion"] = f"{r['completed_pct']:.1f}"
        macros[f"{prefix}Rms"] = bc.fmt(r['mean_rms_tracking_m'])
        macros[f"{prefix}RecoverySteps"] = f"{r['recovery_steps_per_run']:.1f}"

    for prefix, _, first_seed, params, keys, scales in _groups(seeds):
        for key in keys:
            for scale in scales:
                put(f"{prefix}{MACRO_KEYS[key]}{SCALE_WORDS[scale]}", by[key, scale, first_seed, params.mass])
    macros["ExcHeavyMass"] = f"{mass:g}"
    bc.write_macros(out / "excursion_macros.tex", macros, "benchmarks/bench_excursions.py")
    return macros


def main(argv=None) -> dict:
    args, out = bc.command_line(
        __doc__, argv, "bench_excursions", "smoke run: 2 seeds, output to a temporary folder",
        ("--seeds", {"type": int, "default": None, "help": "seeds per variant and scale (default 150, quick 4)"}),
        ("--replot", {"action": "store_true", "help": "rewrite the outputs from the CSV of a previous run"}))
    seeds = args.seeds or (2 if args.quick else 150)
    t0 = time.perf_counter()
    if args.replot:  # presentation only: the records, wall time and machine of the last run, re-read
        import csv

        with open(out / "excursion_variants.csv") as f:
            text = ("variant", "label")
            rows = [{k: (v if k in text else float(v)) for k, v in r.items()} for r in csv.DictReader(f)]
        for r in rows:
            r["runs"], r["first_seed"] = int(r["runs"]), int(r["first_seed"])
        seeds = rows[0]["runs"]
        previous = (out / "excursion_variants.md").read_text()
        wall = float(previous.split("Wall time ")[1].split(" s")[0])
        machine = previous.split("## Machine\n\n")[1].rstrip("\n")
    else:
        machine = bc.machine_markdown(bc.machine_info())
        with ProcessPoolExecutor(2) as pool:
            rows = run(seeds, pool)
        wall = time.perf_counter() - t0
    macros = write_outputs(out, rows, seeds, machine, wall)
    for r in rows:
        print(f"{r['label']:34s} s={r['push_scale']:g} seeds {r['first_seed']}+: deepest median "
              f"{r['median_deepest_m']:.3f} worst "
              f"{r['worst_deepest_m']:.2f} m, final error median {r['median_final_error_m']:.3f} max "
              f"{r['max_final_error_m']:.2f} m, settled {r['settled_pct']:.1f} %")
    print(f"Results written to {out}")
    return {"rows": rows, "macros": macros, "output_dir": out}


if __name__ == "__main__":
    main()
