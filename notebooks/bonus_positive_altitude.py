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
# # Bonus — The looping with a positive altitude
#
# Same looping from the origin, now with the state constraint $p_y \ge 0$ on every knot:
# **hard** in the trajectory optimization, **soft** (exact L1 penalty) in the MPC, because after
# a push the next predicted states may be unable to satisfy it whatever the controller does, and
# a hard constraint would then make the QP infeasible exactly when control matters most.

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
# ## Trajectory optimization with $p_y \ge 0$ (hard)
#
# The bound enters every SQP subproblem as linear inequality rows; the multipliers show where it is active.

# %%
free = ql.solve_looping(params)
bounded = ql.solve_looping(params, min_altitude=0.0)
problem = ql.looping_problem(params, min_altitude=0.0)
for name, r in (("unconstrained", free), ("p_y >= 0", bounded)):
    mm = ql.loop_metrics(r.states, problem.x_ref)
    print(f"{name:14s} status {r.status}, iterations {r.iterations}, cost {r.cost:.3f}, "
          f"rotation {mm.rotation:.4f} rad, min altitude {mm.min_altitude:.4f} m")
active = np.flatnonzero(bounded.state_bound_multipliers[:, 2] < -1e-8)
print("knots where p_y >= 0 is active:", active.size, "from t =", active.min() * params.dt, "s to",
      active.max() * params.dt, "s")

# %% tags=["nbval-ignore-output"]
t = np.arange(problem.horizon + 1) * params.dt
fig = viz.plot_states_controls(t, bounded.states, bounded.controls, reference=problem.x_ref,
                               u_ref=problem.u_ref, params=params, title="Bonus: optimal looping with p_y >= 0",
                               label="SQP optimum, p_y >= 0")
viz.save_figure(fig, "bonus_states_controls", FIG)
viz.show_figure(fig)

# %% tags=["nbval-ignore-output"]
fig = viz.plot_path({"unconstrained": free.states, "p_y >= 0": bounded.states}, reference=problem.x_ref,
                         min_altitude=0.0, title="Paths with and without the altitude constraint")
viz.save_figure(fig, "bonus_paths", FIG)
viz.show_figure(fig)

# %% [markdown]
# ## MPC with the soft altitude constraint, with and without pushes

# %%
mpc = ql.MPCController(params, min_altitude=0.0, plan=bounded)
steps = int(round(10.0 / params.dt))
t, z0, u0 = ql.simulate(np.zeros(6), mpc, steps, disturbance=False, params=params)
print(f"undisturbed: min altitude {z0[2].min():.2e} m (>= -1e-6: {z0[2].min() >= -1e-6})")
mpc.reset()
SEED = 0
t, z, u = ql.simulate(np.zeros(6), mpc, steps, disturbance=True, seed=SEED, params=params)
mb = ql.loop_metrics(z, mpc.reference_states[: steps + 1])
print(f"with pushes (seed {SEED}): completed {mb.completed}, min altitude {mb.min_altitude:.3f} m, "
      f"max tracking error {mb.max_tracking_error:.3f} m, thrusts in [{u.min():.2f}, {u.max():.2f}] N")

# %% tags=["nbval-ignore-output"]
push_times = t[ql.push_steps(steps, params) + 1]
fig = viz.plot_states_controls(t, z.T, u.T, reference=mpc.reference_states[: steps + 1],
                               u_ref=mpc.reference_controls[:steps], params=params, push_times=push_times,
                               title="Bonus: MPC with soft p_y >= 0 under pushes (seed 0)", label="MPC (RTI)")
viz.save_figure(fig, "bonus_mpc_states_controls", FIG)
viz.show_figure(fig)

# %% [markdown]
# The course simulator returns state-major arrays, `z` of shape (6, T+1) and `u` of shape (2, T); the
# plots take them time-major, hence `z.T` and `u.T`. The animation plays in real time around the loop
# and four times faster once the plan hovers again after it, where the MPC only catches the pushes
# (the time label says so).

# %%
anim = viz.animate_robot(z.T, u.T, dt=params.dt, params=params, reference=mpc.reference_states[: steps + 1],
                         fps_max=12.5, title="Bonus: MPC with p_y >= 0 and pushes")
viz.save_gif(anim, FIG / "bonus_mpc.gif")
plt.close("all")

# %% [markdown]
# ![Bonus: MPC with p_y >= 0 and pushes](../figures/bonus_mpc.gif)

# %% tags=["nbval-ignore-output"]
fig = viz.filmstrip(z.T, u.T, params=params, reference=mpc.reference_states[: steps + 1], window=(0.8, 4.0),
                    title="Bonus: soft p_y >= 0, pushes, t = 0.8-4 s")
viz.save_figure(fig, "bonus_filmstrip", FIG)
viz.show_figure(fig)

# %%
mf = ql.loop_metrics(free.states, problem.x_ref)
mbd = ql.loop_metrics(bounded.states, problem.x_ref)
_ = viz.write_macros(FIG / "bonus_macros.tex", {
    "BonusFreeMinAlt": f"{mf.min_altitude:.3f}",
    "BonusPlanMinAlt": f"{max(mbd.min_altitude, 0.0):.1e}" if mbd.min_altitude > -1e-9 else f"{mbd.min_altitude:.1e}",
    "BonusPlanCost": f"{bounded.cost:.2f}",
    "BonusFreeCost": f"{free.cost:.2f}",
    "BonusPlanIterations": bounded.iterations,
    "BonusActiveKnots": active.size,
    "BonusUndisturbedMinAlt": f"{z0[2].min():.1e}",
    "BonusPushMinAlt": f"{mb.min_altitude:.3f}",
    "BonusPushCompleted": "yes" if mb.completed else "no",
}, header="notebooks/bonus_positive_altitude.ipynb")

# %% [markdown]
# ## Conclusion
#
# As a hard constraint, $p_y \ge 0$ costs the optimal looping little: the SQP converges in as many
# iterations as without it, the cost rises slightly, and the path that used to dip below the ground at
# the bottom of the loop now rides on $p_y = 0$ there, where the bound is active. The soft version in the
# MPC keeps the undisturbed flight above the ground; under pushes it lets the quadrotor dip a couple of
# centimetres below it for an instant instead of losing the QP, and the loop is still completed.
