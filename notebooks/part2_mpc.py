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
# # Part 2 — Model predictive control of the looping under random pushes
#
# A receding-horizon controller built on the Part-1 machinery tracks the Part-1 optimal trajectory
# on the course simulator, which pushes the quadrotor every second (uniform draws in $[-1,1]$ added
# to $v_x$, $v_y$ and $\omega$).

# %% tags=["nbval-ignore-output"]
# %matplotlib inline
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import quadrotor_lib as ql
from quadrotor_lib import viz
from quadrotor_lib.robustness import robustness_study, summarize

FIG = Path("../figures")
FIG.mkdir(exist_ok=True)
params = ql.QuadrotorParams()  # course values: m=0.5, I=0.1, r=0.15, g=9.81, dt=0.04, 0 <= u <= 10
print(params)

# %% [markdown]
# ## MPC design
#
# At each control step $i$, from the measured state $\hat x$, the controller solves
# $$
# \min_{x,u} \sum_{k=0}^{N-1} \|x_k - x^\star_{i+k}\|^2_{Q} + \|u_k - u^\star_{i+k}\|^2_{R}
#   + \|x_N - x^\star_{i+N}\|^2_{Q_N}
# \quad\text{s.t.}\quad x_0 = \hat x,\; x_{k+1} = F(x_k,u_k),\; 0 \le u_k \le 10,
# $$
# with horizon $N = 50$ (2 s), where $(x^\star, u^\star)$ is the Part-1 **optimal trajectory** (dynamically
# feasible, so without pushes the MPC reproduces it exactly), held at the final hover past its end. The
# control law applies the first control $u_0$ of the solution.
#
# * **Warm start:** the previous solution (states, controls, costates) shifted by one step.
# * **Real-time iteration (RTI):** one SQP iteration — one sparse QP solved by Clarabel — per step, with
#   the Gauss-Newton Hessian (convex, nearly exact when tracking a feasible plan). `mode="sqp"` iterates to
#   convergence instead.
# * **Fallback:** if a QP fails, the next control of the shifted previous plan is applied and counted;
#   the returned control is always finite and inside the thrust bounds.

# %%
plan = ql.solve_looping(params)          # Part-1 optimal trajectory
mpc = ql.MPCController(params, horizon=50, mode="rti", plan=plan)
print("plan:", plan.status, "| MPC horizon:", mpc.horizon, "steps =", mpc.horizon * params.dt, "s")
print("Q =", np.diag(mpc.problem.Q), " R =", np.diag(mpc.problem.R), " Q_N = ", mpc.weights.terminal_scale, "Q")

# %% [markdown]
# ## A 10 s run with a random push every second (seed 0)

# %%
SEED = 0
steps = int(round(10.0 / params.dt))
t, z, u = ql.simulate(np.zeros(6), mpc, steps, disturbance=True, seed=SEED, params=params)
push_times = t[ql.push_steps(steps, params) + 1]
m = ql.loop_metrics(z, mpc.reference_states[: steps + 1])
print(f"loop completed: {m.completed}  rotation {m.rotation:.3f} rad, closure {m.closure_error:.3f} m")
print(f"final position error: {m.final_position_error:.3f} m")
print(f"max / RMS tracking error: {m.max_tracking_error:.3f} / {m.rms_tracking_error:.3f} m")
print(f"thrust range: [{u.min():.3f}, {u.max():.3f}] N, finite: {np.isfinite(u).all()}")
print("QP failures:", mpc.stats.failures)

# %% tags=["nbval-ignore-output"]
s = mpc.stats.summary()
print(f"solve time per step: median {1e3 * s['median_solve_time']:.2f} ms, "
      f"p99 {1e3 * s['p99_solve_time']:.2f} ms, max {1e3 * s['max_solve_time']:.2f} ms "
      f"(control period {1e3 * params.dt:.0f} ms)")
fig = viz.plot_solve_times({"RTI (Clarabel)": np.array(mpc.stats.solve_time)}, period=params.dt)
viz.show_figure(fig)

# %% tags=["nbval-ignore-output"]
fig = viz.plot_states_controls(t, z.T, u.T, reference=mpc.reference_states[: steps + 1],
                               u_ref=mpc.reference_controls[:steps], params=params,
                               push_times=push_times, title="Part 2: MPC under random pushes (seed 0)",
                               label="MPC (RTI)")
viz.save_figure(fig, "part2_states_controls", FIG)
viz.show_figure(fig)

# %% [markdown]
# The course simulator returns state-major arrays, `z` of shape (6, T+1) and `u` of shape (2, T); the
# plots take them time-major, hence `z.T` and `u.T`. The animation plays in real time around the loop
# and four times faster once the plan hovers again after it, where the MPC only catches the pushes
# (the time label says so).

# %%
anim = viz.animate_robot(z.T, u.T, dt=params.dt, params=params, reference=mpc.reference_states[: steps + 1],
                         fps_max=12.5, title="Part 2: MPC with pushes")
viz.save_gif(anim, FIG / "part2_mpc.gif")
plt.close("all")

# %% [markdown]
# ![Part 2: MPC with pushes](../figures/part2_mpc.gif)

# %% tags=["nbval-ignore-output"]
fig = viz.filmstrip(z.T, u.T, params=params, reference=mpc.reference_states[: steps + 1], window=(0.8, 4.0),
                    title="Part 2: MPC with pushes, t = 0.8-4 s")
viz.save_figure(fig, "part2_filmstrip", FIG)
viz.show_figure(fig)

# %% [markdown]
# ## A short robustness study
#
# The same disturbed 10 s run for a few seeds (the 100-seed study is in `benchmarks/`). A loop counts
# as completed when the body turns at least $2\pi - 0.3$ rad and the path comes back within 0.3 m of
# the start afterwards.

# %%
records = robustness_study(seeds=range(1, 9), processes=2, plan=plan)
for r in records:
    print(f"seed {r.seed}: completed {r.completed}, rotation {r.rotation:.2f} rad, "
          f"closure {r.closure_error:.3f} m, max error {r.max_tracking_error:.3f} m, failures {r.qp_failures}")
summary = summarize(records)
print(f"completion rate: {summary['completion_rate']:.0%}")
_ = viz.write_macros(FIG / "part2_macros.tex", {
    "PartTwoSeed": SEED,
    "PartTwoRotation": f"{m.rotation:.3f}",
    "PartTwoClosure": f"{m.closure_error:.2g}",
    "PartTwoMaxErr": f"{m.max_tracking_error:.3f}",
    "PartTwoRmsErr": f"{m.rms_tracking_error:.3f}",
    "PartTwoFinalErr": f"{m.final_position_error:.3f}",
    "PartTwoFailures": mpc.stats.failures,
    "PartTwoNotebookRuns": summary["runs"],
    "PartTwoNotebookRate": f"{100 * summary['completion_rate']:.0f}",
}, header="notebooks/part2_mpc.ipynb")

# %% [markdown]
# ## Conclusion
#
# One real-time iteration per control step is enough: tracking the Part-1 plan, the MPC completes the
# looping through a random push every second, with thrusts always inside $[0, 10]$ N, no QP failure,
# and solve times far below the 40 ms control period. The pushes cost tracking accuracy (tens of
# centimetres at the worst moment), not the manoeuvre: every seed of the short study completes the
# loop. The 100-seed study and the comparison with an IPOPT NMPC are in `benchmarks/` and the report.
