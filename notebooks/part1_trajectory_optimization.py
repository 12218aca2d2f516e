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
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import quadrotor_lib as ql
from quadrotor_lib import viz

FIG = Path("../figures")
FIG.mkdir(exist_ok=True)
params = ql.QuadrotorParams()  # course values: m=0.5, I=0.1, r=0.15, g=9.81, dt=0.04, 0 <= u <= 10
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
# `quadrotor_lib.model` implements $F$, its Jacobians $A_k = \partial F/\partial x$, $B_k = \partial F/\partial u$
# and its second derivatives, vectorized over the whole trajectory (the tests check them against finite differences).

# %% [markdown]
# ## Cost design
#
# The reference is a circle of radius $R$ centred at $(0, R)$, travelled by the angle $\varphi(t)$:
# $\bar p_x = R\sin\varphi$, $\bar p_y = R(1-\cos\varphi)$, with $\varphi$ rising from $0$ to $2\pi$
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
# Each SQP iteration solves a sparse QP (exact Lagrangian Hessian with a curvature safeguard,
# linearized dynamics, thrust bounds) with **Clarabel through `qpsolvers`**, then a backtracking
# line search on an exact L1 merit function. Convergence is declared on KKT measures: primal
# infeasibility $\le 10^{-8}$ and stationarity $\le 10^{-6}$. The initial guess is the
# differentially flat trajectory of the reference path (it already loops).

# %%
result = ql.solve_looping(params, horizon=250, design=design)
print(result.status, "-", result.message)
print("iterations:", result.iterations)
print(f"cost: {result.cost:.6f}")
print(f"primal infeasibility: {result.primal_infeasibility:.1e}  (tolerance 1e-8)")
print(f"stationarity below 1e-6: {result.stationarity <= 1e-6}")

# %% tags=["nbval-ignore-output"]
print(f"solve time: {1e3 * result.solve_time:.1f} ms")
print({k: f"{1e3 * v:.1f} ms" for k, v in result.time_breakdown().items()})

# %% tags=["nbval-ignore-output"]
fig = viz.plot_convergence(result, title="SQP convergence (N = 250)")
viz.save_figure(fig, "part1_convergence", FIG)
viz.show_figure(fig)

# %% [markdown]
# ## States and controls against time

# %% tags=["nbval-ignore-output"]
t = np.arange(problem.horizon + 1) * params.dt
fig = viz.plot_states_controls(t, result.states, result.controls, reference=problem.x_ref,
                               u_ref=problem.u_ref, params=params, title="Part 1: optimal looping",
                               label="SQP optimum")
viz.save_figure(fig, "part1_states_controls", FIG)
viz.show_figure(fig)

# %% tags=["nbval-ignore-output"]
fig = viz.plot_path({"SQP optimum": result.states}, reference=problem.x_ref, title="Path in the plane")
viz.save_figure(fig, "part1_path", FIG)
viz.show_figure(fig)

# %% [markdown]
# ## Animation and filmstrip

# %% [markdown]
# The animation plays in real time while the quadrotor flies the loop and four times faster during the
# final hover (the time label says so). It is saved to `figures/` and shown from there, so the notebook
# does not carry a second copy of it.

# %%
anim = viz.animate_robot(result.states, result.controls, dt=params.dt, params=params,
                         reference=problem.x_ref, fps_max=12.5, title="Part 1: optimal looping")
viz.save_gif(anim, FIG / "part1_looping.gif")
plt.close("all")

# %% [markdown]
# ![Part 1: animation of the optimal looping](../figures/part1_looping.gif)

# %% tags=["nbval-ignore-output"]
fig = viz.filmstrip(result.states, result.controls, params=params, reference=problem.x_ref,
                    title="Part 1: snapshots of the looping")
viz.save_figure(fig, "part1_filmstrip", FIG)
viz.show_figure(fig)

# %% [markdown]
# ## Loop metrics

# %%
m = ql.loop_metrics(result.states, problem.x_ref)
residual = np.abs(problem.dynamics_defects(result.states, result.controls)).max()
print(f"body rotation: {m.rotation:.4f} rad (2 pi = {2 * np.pi:.4f})")
print(f"final position error: {m.final_position_error:.2e} m")
print(f"min altitude: {m.min_altitude:.4f} m")
print(f"max distance to the time-synchronised reference: {m.max_tracking_error:.4f} m")
print(f"thrust range: [{result.controls.min():.3f}, {result.controls.max():.3f}] N")
print(f"max Euler residual: {residual:.1e}")
print("loop completed:", m.completed)
_ = viz.write_macros(FIG / "part1_macros.tex", {
    "PartOneIterations": result.iterations,
    "PartOneCost": f"{result.cost:.2f}",
    "PartOneRotation": f"{m.rotation:.4f}",
    "PartOneFinalError": f"{m.final_position_error:.1e}",
    "PartOneMinAltitude": f"{m.min_altitude:.3f}",
    "PartOneMaxTrackErr": f"{m.max_tracking_error:.3f}",
    "PartOneUmin": f"{result.controls.min():.2f}",
    "PartOneUmax": f"{result.controls.max():.2f}",
    "PartOneResidual": f"{residual:.0e}",
    "PartOnePrimal": f"{result.primal_infeasibility:.0e}",
}, header="notebooks/part1_trajectory_optimization.ipynb")

# %% [markdown]
# ## Conclusion
#
# The optimum turns the body through $2\pi$ while flying the circle, ends hovering at the origin,
# keeps both thrusts strictly inside $[0, 10]$ N and satisfies the Euler dynamics to solver precision.
# It dips slightly below $p_y = 0$ at the bottom: the Bonus notebook adds the constraint $p_y \ge 0$.
