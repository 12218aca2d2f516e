# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.6
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Part 1 — Trajectory optimization of a looping with our own SQP
#
# The planar quadrotor of the course has state $x = [p_x, v_x, p_y, v_y, \theta, \omega]$ and
# control $u = [u_1, u_2]$ (the two rotor thrusts). This notebook discretizes the dynamics,
# designs a cost whose optimum is a **looping** (one vertical circle with a full $2\pi$ body
# rotation), solves it over $N = 250$ steps (10 s) with the SQP solver of `quadrotor_lib`,
# and plots the result. All algorithms live in the library; the notebook only calls, plots
# and explains.

# %% tags=["nbval-ignore-output"]
# %matplotlib inline
from dataclasses import replace

import matplotlib.pyplot as plt
import numpy as np

import quadrotor_lib as ql
from quadrotor_lib import viz
from quadrotor_lib.course.analysis import active_bounds

FIG = viz.figures_dir()  # ../figures, or $QUADROTOR_FIGURES (make test writes to a temporary folder)
params = ql.QuadrotorParams()  # course values: m=0.5, I=0.1, r=0.15, g=9.81, dt=0.04, 0 <= u <= 10
MID_LOOP = round((ql.LoopingDesign().t_start + ql.LoopingDesign().duration / 2) / params.dt)  # mid-loop step
print(params)

# %% [markdown]
# ## Model and discretization
#
# Continuous dynamics:
# $$
# \dot p_x = v_x,\quad m\,\dot v_x = -(u_1+u_2)\sin\theta,\quad
# \dot p_y = v_y,\quad m\,\dot v_y = (u_1+u_2)\cos\theta - m g,\quad
# \dot\theta = \omega,\quad I\,\dot\omega = r\,(u_1-u_2).
# $$
# Explicit Euler with step $\Delta t$ gives the discrete model $x_{k+1} = F(x_k,u_k) = x_k + \Delta t\, f(x_k,u_k)$:
# $$
# \begin{aligned}
# p_{x,k+1} &= p_{x,k} + \Delta t\, v_{x,k}, &
# v_{x,k+1} &= v_{x,k} - \tfrac{\Delta t}{m}(u_{1,k}+u_{2,k})\sin\theta_k,\\
# p_{y,k+1} &= p_{y,k} + \Delta t\, v_{y,k}, &
# v_{y,k+1} &= v_{y,k} + \Delta t\left(\tfrac{u_{1,k}+u_{2,k}}{m}\cos\theta_k - g\right),\\
# \theta_{k+1} &= \theta_k + \Delta t\, \omega_k, &
# \omega_{k+1} &= \omega_k + \tfrac{\Delta t\, r}{I}(u_{1,k}-u_{2,k}).
# \end{aligned}
# $$
# `quadrotor_lib.course.model` implements $F$, its Jacobians
# $A_k = \partial F/\partial x$, $B_k = \partial F/\partial u$
# and its second derivatives, vectorized over the whole trajectory (the tests check them against finite differences).

# %% [markdown]
# ## Cost design
#
# The geometric reference is a circle of radius $R_c$ centred at $(0, R_c)$, travelled by the angle $\varphi(t)$:
# $\bar p_x = R_c\sin\varphi$, $\bar p_y = R_c(1-\cos\varphi)$, with $\varphi$ rising from $0$ to $2\pi$
# along a quintic smooth step between $t_0$ and $t_0+T$ (hover before and after). The reference body
# angle is $\bar\theta = \varphi$, so the thrust direction $(-\sin\theta, \cos\theta)$ points to the
# centre, *into* the loop: following it means turning the body through a full $2\pi$. Velocities and
# rate are the derivatives of this path; the reference thrust is hover, $\bar u = mg/2$.
#
# $$
# J = \sum_{k=0}^{N-1} \left[(x_k-\bar x_k)^\top Q (x_k-\bar x_k) + (u_k-\bar u_k)^\top R (u_k-\bar u_k)\right]
#   + (x_N-\bar x_N)^\top Q_N (x_N-\bar x_N),
# $$
# subject to $x_0 = 0$, $x_{k+1} = F(x_k,u_k)$ and $0 \le u_{i,k} \le 10$. This reference is not
# dynamically feasible (gravity and the tangential acceleration tilt the thrust away from the centre),
# so the optimizer really has to trade position, angle and thrust; the strong terminal weight makes it
# end hovering at the origin.

# %%
design = ql.LoopingDesign()
problem = ql.looping_problem(params, horizon=250, design=design)
print(design)
print("Q   =", np.diag(design.Q))
print("R   =", np.diag(design.R))
print("Q_N =", np.diag(design.Q_terminal))
print("N =", problem.horizon, " horizon length =", problem.horizon * params.dt, "s")

# %% [markdown]
# ## SQP solve
#
# Each SQP iteration solves a sparse QP (exact Lagrangian Hessian, accepted when the step is a local
# minimizer of its QP, with an inertia correction otherwise; linearized dynamics, thrust bounds), then a
# backtracking line search with IPOPT's filter (the exact L1 merit function when the filter finds no step).
# The QP is solved by a primal-dual active-set method on its KKT system (factored by a Riccati recursion),
# starting from the previous QP's active bounds; a QP whose active set does not settle goes to an
# interior-point method on the same recursion, and past it to **Clarabel through `qpsolvers`**
# (`SQPOptions(qp_solver="clarabel")` sends every QP there). Convergence is
# declared on KKT measures: primal infeasibility $\le 10^{-8}$ and stationarity $\le 10^{-6}$. The
# initial guess is the differentially flat trajectory of the reference path (it already loops).

# %%
result = ql.solve_looping(params, horizon=250, design=design)
print(result.status, "-", result.message)
print("iterations:", result.iterations)
print(f"cost: {result.cost:.6f}")
print(f"primal infeasibility: {viz.format_bound(result.primal_infeasibility, 1e-9)}  (tolerance 1e-8)")
print("KKT factorizations:", sum(h.kkt_solves for h in result.history), "| Clarabel calls:",
      sum(h.qp_solves for h in result.history))
print(f"stationarity below 1e-6: {result.stationarity <= 1e-6}")

# %% tags=["nbval-ignore-output"]
# the first solve of a session also loads the solver's compiled kernels (numba): time a second one
timed = ql.solve_looping(params, horizon=250, design=design)
print(f"solve time: {1e3 * timed.solve_time:.1f} ms (first solve, with the kernels' loading: "
      f"{1e3 * result.solve_time:.0f} ms)")
print({k: f"{1e3 * v:.1f} ms" for k, v in timed.time_breakdown().items()})

# %% tags=["nbval-ignore-output"]
fig = viz.plot_convergence(result, title="SQP convergence ($N = 250$)")
viz.save_figure(fig, "part1_convergence", FIG)
viz.show_figure(fig)

# %% [markdown]
# ## States and controls against time

# %% tags=["nbval-ignore-output"]
fig = viz.plot_plan(result, problem, params, title="Part 1: optimal looping", label="plan (SQP optimum)")
viz.save_figure(fig, "part1_states_controls", FIG)
viz.show_figure(fig)

# %% tags=["nbval-ignore-output"]
fig = viz.plot_path({"SQP optimum": result.states}, reference=problem.x_ref,
                    reference_label="geometric reference", title="Path in the plane")
viz.save_figure(fig, "part1_path", FIG)
viz.show_figure(fig)

# %% [markdown]
# ## Animation and filmstrip

# %% [markdown]
# The animation plays in real time while the quadrotor flies the loop and four times faster during the
# final hover (the time label says so). It is saved to `figures/` and shown from there, so the notebook
# does not carry a second copy of it.

# %%
# the GIF shown below, and the smaller copy the PDF embeds (its frames unpacked when the report is built)
report_frames = viz.save_animations(result.states, result.controls, FIG / "part1_looping.gif",
                                         FIG / "part1_frames.gif", title="Part 1: optimal looping", max_frames=50,
                                         dt=params.dt, params=params, reference=problem.x_ref,
                                         reference_label="geometric reference", fps_max=12.5)

# %% [markdown]
# ![Part 1: animation of the optimal looping](../figures/part1_looping.gif)

# %% tags=["nbval-ignore-output"]
fig = viz.filmstrip(result.states, result.controls, params=params, reference=problem.x_ref,
                    reference_label="geometric reference",
                    title="Part 1: snapshots of the looping")
viz.save_figure(fig, "part1_filmstrip", FIG)
viz.show_figure(fig)

# %% [markdown]
# ## Loop metrics

# %%
m = ql.loop_metrics(result.states, problem.x_ref)
residual = np.abs(problem.dynamics_defects(result.states, result.controls)).max()
print(f"body rotation: {m.rotation:.4f} rad (2 pi = {2 * np.pi:.4f})")
print(f"final position error: {viz.format_bound(m.final_position_error, 1e-6)} m")
print(f"min altitude: {m.min_altitude:.4f} m")
print(f"max distance to the time-synchronised reference: {m.max_tracking_error:.4f} m")
print(f"thrust range: [{result.controls.min():.3f}, {result.controls.max():.3f}] N")
print(f"max Euler residual: {viz.format_bound(residual, 1e-9)}")
print("loop completed:", m.completed)

# %% [markdown]
# ## Why these weights: an ablation
#
# Each row changes one weight of the design above and solves again from the same initial guess. The
# position weight makes the circle the main objective; the angle weight $q_\theta$ keeps the body aligned
# with the thrust direction the circle needs (without it the optimum still rotates through $2\pi$, because
# only a turning body can produce the centripetal force, but it follows the reference attitude more loosely);
# the rate weight $q_\omega$ and the velocity weight $q_v$ damp the motion; the thrust weight $R$ trades
# tracking against effort; the terminal weight matters little here because the last 6.5 s are a hover on the
# reference, and it is kept so that a shorter horizon still ends at the origin. The table below is what the
# report quotes.

# %%
variants = {
    "nominal design": design,
    "$q_\\theta = 0$": replace(design, q_angle=0.0),
    "$q_v = 0$": replace(design, q_velocity=0.0),
    "$q_\\omega = 0$": replace(design, q_rate=0.0),
    "$Q_N = 0$": replace(design, q_terminal=0.0),
    "$R \\times 10$": replace(design, r_thrust=10 * design.r_thrust),
    "$R / 10$": replace(design, r_thrust=design.r_thrust / 10),
    "$q_p / 10$": replace(design, q_position=design.q_position / 10),
}
rows, summary = [], []
for name, d in variants.items():
    r = ql.solve_looping(params, horizon=250, design=d)
    x_ref = ql.looping_problem(params, horizon=250, design=d).x_ref
    mv = ql.loop_metrics(r.states, x_ref)
    angle_err = np.abs(r.states[:, 4] - x_ref[:, 4]).max()
    rows.append((name, r.iterations, mv.rotation, mv.max_tracking_error, angle_err, mv.final_position_error,
                 r.controls.min(), r.controls.max(), mv.min_altitude))
    summary.append(f"{name:24s} {r.status}, {r.iterations} it, rotation {mv.rotation:.4f} rad, "
                   f"max error {mv.max_tracking_error:.3f} m, max angle error {angle_err:.3f} rad, "
                   f"final error {viz.format_bound(mv.final_position_error, 1e-6)} m, "
                   f"u in [{r.controls.min():.2f}, {r.controls.max():.2f}] N")
print("\n".join(summary))  # one print: the output does not split with the solve times
def num(spec):
    return lambda x: f"\\num{{{x:{spec}}}}"


ablation = viz.Table([  # the LaTeX table of the rows above (variant, iterations, rotation, errors, thrusts, altitude)
    viz.Column("variant", 0, tex=str), viz.Column("iter.", 1, tex=str),
    viz.Column(r"rotation [\si{rad}]", 2, tex=num(".4f")),
    viz.Column(r"$\max\|p - \bar p\|$ [\si{m}]", 3, tex=num(".3f")),
    viz.Column(r"$\max|\theta - \bar\theta|$ [\si{rad}]", 4, tex=num(".3f")),
    viz.Column(r"$\|p_N - p_0\|$ [\si{m}]", 5, tex=lambda x: f"\\num{{{viz.format_bound(x, 1e-6)}}}"),
    viz.Column(r"thrust range [\si{N}]", lambda r: r[6:8], tex=lambda u: f"\\num{{{u[0]:.2f}}}--\\num{{{u[1]:.2f}}}"),
    viz.Column(r"lowest $p_y$ [\si{m}]", 8, tex=num(".3f")),
])
ablation.write(rows, tex=FIG / "part1_ablation.tex")

# %% [markdown]
# ## An aggressive looping: the thrust bounds become active
#
# The design above never touches the bounds (thrusts strictly inside $[0, 10]$ N). Flying the same circle in
# 1.6 s instead of 2.5 s needs more thrust than the rotors have at the bottom and less than zero at the top:
# the optimum rides on the bounds there. The multipliers of the bound rows (`control_bound_multipliers`)
# show the active set: nonzero exactly where a thrust sits on a bound.

# %%
fast = replace(design, duration=1.6)
agg = ql.solve_looping(params, horizon=250, design=fast)
agg_problem = ql.looping_problem(params, horizon=250, design=fast)
ma = ql.loop_metrics(agg.states, agg_problem.x_ref)
act = active_bounds(agg.controls, agg.control_bound_multipliers, params)
print(agg.status, "iterations", agg.iterations, f"rotation {ma.rotation:.4f} rad")
print("active upper bounds:", int((act > 0).sum()), " active lower bounds:", int((act < 0).sum()))
print(f"largest bound multiplier: {np.abs(agg.control_bound_multipliers).max():.2f}")

# %% tags=["nbval-ignore-output"]
tu = np.arange(problem.horizon) * params.dt
fig, axes = plt.subplots(2, 1, figsize=(6.3, 3.6), sharex=True, layout="constrained")
for j, ax in enumerate(axes):
    ax.step(tu, agg.controls[:, j], where="post", color=viz.COLORS[0], label="plan, loop in 1.6 s")
    ax.step(tu, result.controls[:, j], where="post", color="0.6", linewidth=0.9, label="plan, loop in 2.5 s")
    for sign, marker in ((1, "v"), (-1, "^")):
        k = np.flatnonzero(act[:, j] == sign)
        ax.plot(tu[k], agg.controls[k, j], marker, color=viz.COLORS[1], markersize=3.5, linestyle="",
                label="on a bound (nonzero bound multiplier)" if (j, sign) == (0, 1) else None)
    ax.axhline(params.u_min, color="0.3", linestyle=":", linewidth=0.8)
    ax.axhline(params.u_max, color="0.3", linestyle=":", linewidth=0.8)
    ax.set_ylabel(viz.control_label(j))
    ax.set_xlim(0.8, 3.0)
axes[-1].set_xlabel("$t$ [s]")
fig.legend(*axes[0].get_legend_handles_labels(), loc="outside upper center", ncols=3, fontsize=8)  # off the data
viz.save_figure(fig, "part1_aggressive", FIG)
viz.show_figure(fig)

# %% [markdown]
# The numbers the report quotes:

# %%
_ = viz.write_macros(FIG / "part1_macros.tex", {
    "PartOneIterations": result.iterations,
    "PartOneCost": f"{result.cost:.2f}",
    "PartOneRotation": f"{m.rotation:.4f}",
    "PartOneFinalError": viz.format_bound(m.final_position_error, 1e-6),
    "PartOneMinAltitude": f"{m.min_altitude:.3f}",
    "PartOneMaxTrackErr": f"{m.max_tracking_error:.3f}",
    "PartOneUmin": f"{result.controls.min():.2f}",
    "PartOneUmax": f"{result.controls.max():.2f}",
    "PartOneResidual": viz.format_bound(residual, 1e-9, ".0e"),
    "PartOnePrimal": viz.format_bound(result.primal_infeasibility, 1e-9, ".0e"),
    "PartOneClosure": viz.format_bound(m.closure_error, 1e-6),
    "PartOneHorizon": problem.horizon,
    **report_frames.macros("PartOne", poster_step=MID_LOOP),  # the animation; its poster: mid-loop
    "AggDuration": f"{fast.duration:.1f}",
    "AggIterations": agg.iterations,
    "AggRotation": f"{ma.rotation:.4f}",
    "AggActiveUpper": int((act > 0).sum()),
    "AggActiveLower": int((act < 0).sum()),
    "AggMaxMultiplier": f"{np.abs(agg.control_bound_multipliers).max():.2f}",
    "AggMaxErr": f"{ma.max_tracking_error:.3f}",
    "AggCost": f"{agg.cost:.2f}",
    "DesignQPosition": f"{design.q_position:g}",
    "DesignQVelocity": f"{design.q_velocity:g}",
    "DesignQAngle": f"{design.q_angle:g}",
    "DesignQRate": f"{design.q_rate:g}",
    "DesignR": f"{design.r_thrust:g}",
    "DesignQTerminal": f"{design.q_terminal:g}",
    "DesignRadius": f"{design.radius:g}",
    "DesignTStart": f"{design.t_start:g}",
    "DesignDuration": f"{design.duration:g}",
    "ParamMass": f"{params.mass:g}",
    "ParamInertia": f"{params.inertia:g}",
    "ParamArm": f"{params.arm:g}",
    "ParamGravity": f"{params.gravity:g}",
    "ParamDt": f"{params.dt:g}",
    "ParamDtMs": f"{1e3 * params.dt:.0f}",
    "ParamUMin": f"{params.u_min:g}",
    "ParamUMax": f"{params.u_max:g}",
    "ParamHoverThrust": f"{params.mass * params.gravity / 2:.4g}",
    "PartOneHorizonSeconds": f"{problem.horizon * params.dt:g}",
    "DesignHoverAfter": f"{problem.horizon * params.dt - design.t_start - design.duration:g}",
}, header="notebooks/part1_trajectory_optimization.ipynb")

# %% [markdown]
# ## Conclusion
#
# The optimum turns the body through $2\pi$ while flying the circle, ends hovering at the origin,
# keeps both thrusts strictly inside $[0, 10]$ N and satisfies the Euler dynamics to solver precision.
# It dips slightly below $p_y = 0$ at the bottom: the Bonus notebook adds the constraint $p_y \ge 0$.
