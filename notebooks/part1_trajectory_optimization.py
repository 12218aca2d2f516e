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

import numpy as np

import quadrotor_lib as ql
from quadrotor_lib import report, viz
from quadrotor_lib.course import experiments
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
# `quadrotor_lib.course.model` implements $F$, its Jacobians $A_k = \partial F/\partial x$,
# $B_k = \partial F/\partial u$ and second derivatives, vectorized over the trajectory (tested against finite
# differences).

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
# Each SQP iteration solves a sparse QP (exact Lagrangian Hessian with an inertia correction where needed,
# linearized dynamics, thrust bounds), then a line search with IPOPT's filter. The QP goes to a primal-dual
# active-set method on its KKT system (a Riccati recursion) from the previous QP's active bounds, then to an
# interior-point method on the same recursion, then to **Clarabel through `qpsolvers`**
# (`SQPOptions(qp_solver="clarabel")` sends every QP there). Converged: primal infeasibility $\le 10^{-8}$,
# scaled stationarity $\le 10^{-6}$. Initial guess: the differentially flat trajectory of the reference path.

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
viz.save_and_show(fig, "part1_convergence", FIG)

# %% [markdown]
# ## States and controls against time

# %% tags=["nbval-ignore-output"]
fig = viz.plot_plan(result, problem, params, title="Part 1: optimal looping", label="plan (SQP optimum)")
viz.save_and_show(fig, "part1_states_controls", FIG)

# %% tags=["nbval-ignore-output"]
fig = viz.plot_path({"SQP optimum": result.states}, reference=problem.x_ref,
                    reference_label="geometric reference", title="Path in the plane")
viz.save_and_show(fig, "part1_path", FIG)

# %% [markdown]
# ## Animation and filmstrip
#
# The animation plays in real time around the loop and four times faster in the final hover (the time label
# says so); it is saved to `figures/` and shown from there.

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
viz.save_and_show(fig, "part1_filmstrip", FIG)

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
# Each row changes one weight and solves again. The position weight makes the circle the objective; $q_\theta$
# keeps the body aligned with the thrust direction the circle needs (without it the body still turns $2\pi$,
# the only way to produce the centripetal force, but follows the reference attitude loosely); $q_\omega$ and
# $q_v$ damp the motion; $R$ trades tracking against effort; $Q_N$ matters little after a 6.5 s hover but
# keeps a shorter horizon ending at the origin.

# %%
rows = experiments.design_ablation(params, experiments.design_variants(design))
print("\n".join(f"{r.variant:24s} {r.status}, {r.iterations} it, rotation {r.rotation:.4f} rad, "
                f"max error {r.max_error:.3f} m, max angle error {r.angle_error:.3f} rad, "
                f"final error {viz.format_bound(r.final_error, 1e-6)} m, u in [{r.u_min:.2f}, {r.u_max:.2f}] N"
                for r in rows))  # one print: the output does not split with the solve times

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
fig = viz.plot_active_thrusts(agg, result, act, params, label="plan, loop in 1.6 s",
                              nominal_label="plan, loop in 2.5 s")
viz.save_and_show(fig, "part1_aggressive", FIG)

# %%
# the numbers the report quotes (part1_macros.tex) and its ablation table (part1_ablation.tex)
_ = report.part1_outputs(FIG, result, problem, design=design, params=params, frames=report_frames,
                         poster_step=MID_LOOP, ablation=rows, aggressive=agg, aggressive_design=fast)

# %% [markdown]
# ## Conclusion
#
# The optimum turns the body through $2\pi$ while flying the circle, ends hovering at the origin,
# keeps both thrusts strictly inside $[0, 10]$ N and satisfies the Euler dynamics to solver precision.
# It dips slightly below $p_y = 0$ at the bottom: the Bonus notebook adds the constraint $p_y \ge 0$.
