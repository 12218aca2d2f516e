r"""The report's numbers of Part 1 (``part1_macros.tex``) and its ablation table (``part1_ablation.tex``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..course.analysis import active_bounds
from ..course.looping import LoopingDesign, looping_problem
from ..course.metrics import loop_metrics
from ..course.model import QuadrotorParams
from ..viz import Column, Table, format_bound, write_macros

__all__ = ["ABLATION_TABLE", "part1_outputs"]


def _num(spec: str):
    return lambda x: f"\\num{{{x:{spec}}}}"


#: The ablation's rows: (variant, iterations, rotation, max position error, max angle error, final error,
#: lowest and highest thrust, lowest altitude).
ABLATION_TABLE = Table([
    Column("variant", 0, tex=str), Column("iter.", 1, tex=str),
    Column(r"rotation [\si{rad}]", 2, tex=_num(".4f")),
    Column(r"$\max\|p - \bar p\|$ [\si{m}]", 3, tex=_num(".3f")),
    Column(r"$\max|\theta - \bar\theta|$ [\si{rad}]", 4, tex=_num(".3f")),
    Column(r"$\|p_N - p_0\|$ [\si{m}]", 5, tex=lambda x: f"\\num{{{format_bound(x, 1e-6)}}}"),
    Column(r"thrust range [\si{N}]", lambda r: r[6:8], tex=lambda u: f"\\num{{{u[0]:.2f}}}--\\num{{{u[1]:.2f}}}"),
    Column(r"lowest $p_y$ [\si{m}]", 8, tex=_num(".3f")),
])


def _plan_macros(result, problem, frames, poster_step: int) -> dict:
    m = loop_metrics(result.states, problem.x_ref)
    residual = np.abs(problem.dynamics_defects(result.states, result.controls)).max()
    return {
        "PartOneIterations": result.iterations, "PartOneCost": f"{result.cost:.3f}",
        "PartOneRotation": f"{m.rotation:.4f}", "PartOneFinalError": format_bound(m.final_position_error, 1e-6),
        "PartOneMinAltitude": f"{m.min_altitude:.3f}", "PartOneMaxTrackErr": f"{m.max_tracking_error:.3f}",
        "PartOneUmin": f"{result.controls.min():.2f}", "PartOneUmax": f"{result.controls.max():.2f}",
        "PartOneResidual": format_bound(residual, 1e-9, ".0e"),
        "PartOnePrimal": format_bound(result.primal_infeasibility, 1e-9, ".0e"),
        "PartOneClosure": format_bound(m.closure_error, 1e-6), "PartOneHorizon": problem.horizon,
        **frames.macros("PartOne", poster_step=poster_step),
    }


def _aggressive_macros(agg, design: LoopingDesign, params: QuadrotorParams) -> dict:
    ma = loop_metrics(agg.states, looping_problem(params, horizon=len(agg.controls), design=design).x_ref)
    act = active_bounds(agg.controls, agg.control_bound_multipliers, params)
    return {
        "AggDuration": f"{design.duration:.1f}", "AggIterations": agg.iterations, "AggRotation": f"{ma.rotation:.4f}",
        "AggActiveUpper": int((act > 0).sum()), "AggActiveLower": int((act < 0).sum()),
        "AggMaxMultiplier": f"{np.abs(agg.control_bound_multipliers).max():.2f}",
        "AggMaxErr": f"{ma.max_tracking_error:.3f}", "AggCost": f"{agg.cost:.2f}",
    }


def _setting_macros(design: LoopingDesign, params: QuadrotorParams, horizon: int) -> dict:
    d, p = design, params
    return {
        "DesignQPosition": f"{d.q_position:g}", "DesignQVelocity": f"{d.q_velocity:g}",
        "DesignQAngle": f"{d.q_angle:g}", "DesignQRate": f"{d.q_rate:g}", "DesignR": f"{d.r_thrust:g}",
        "DesignQTerminal": f"{d.q_terminal:g}", "DesignRadius": f"{d.radius:g}", "DesignTStart": f"{d.t_start:g}",
        "DesignDuration": f"{d.duration:g}", "ParamMass": f"{p.mass:g}", "ParamInertia": f"{p.inertia:g}",
        "ParamArm": f"{p.arm:g}", "ParamGravity": f"{p.gravity:g}", "ParamDt": f"{p.dt:g}",
        "ParamDtMs": f"{1e3 * p.dt:.0f}", "ParamUMin": f"{p.u_min:g}", "ParamUMax": f"{p.u_max:g}",
        "ParamHoverThrust": f"{p.mass * p.gravity / 2:.4g}", "PartOneHorizonSeconds": f"{horizon * p.dt:g}",
        "DesignHoverAfter": f"{horizon * p.dt - d.t_start - d.duration:g}",
    }


def part1_outputs(directory: str | Path, result, problem, *, design: LoopingDesign, params: QuadrotorParams,
                  frames, poster_step: int, ablation: list, aggressive, aggressive_design: LoopingDesign) -> dict:
    """Write ``part1_macros.tex`` and ``part1_ablation.tex`` to ``directory``; return the macros.

    ``result`` solves ``problem`` (the looping of ``design``); ``frames`` is the report's copy of its animation
    (poster at ``poster_step``); ``ablation`` the rows of :data:`ABLATION_TABLE`; ``aggressive`` the solve of
    ``aggressive_design`` (the faster loop, whose thrusts reach their bounds).
    """
    ABLATION_TABLE.write(ablation, tex=Path(directory) / "part1_ablation.tex")
    macros = {**_plan_macros(result, problem, frames, poster_step),
              **_aggressive_macros(aggressive, aggressive_design, params),
              **_setting_macros(design, params, problem.horizon)}
    write_macros(Path(directory) / "part1_macros.tex", macros, header="notebooks/part1_trajectory_optimization.ipynb")
    return macros
