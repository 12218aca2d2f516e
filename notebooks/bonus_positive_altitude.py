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
# Same looping from the origin, now with the state constraint $p_y \ge 0$ on every knot: **hard** in
# the trajectory optimization, and in the MPC a **robust soft** bound: tightened by a back-off derived
# from the push bound, so that the closed-loop altitude stays $\ge 0$ under the course pushes, and soft
# (exact L1 penalty) on top, so that the QP stays feasible after any push.

# %% tags=["nbval-ignore-output"]
# %matplotlib inline

import matplotlib.pyplot as plt
import numpy as np

import quadrotor_lib as ql
from quadrotor_lib import viz
from quadrotor_lib.course.robustness import robustness_study

FIG = viz.figures_dir()  # ../figures, or $QUADROTOR_FIGURES (make test writes to a temporary folder)
params = ql.QuadrotorParams()  # course values: m=0.5, I=0.1, r=0.15, g=9.81, dt=0.04, 0 <= u <= 10
MID_LOOP = round((ql.LoopingDesign().t_start + ql.LoopingDesign().duration / 2) / params.dt)  # mid-loop step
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
          f"rotation {mm.rotation:.4f} rad, min altitude {viz.format_fixed(mm.min_altitude, 1e-4)} m")
active = np.flatnonzero(bounded.state_bound_multipliers[:, 2] < -1e-8)
print("knots where p_y >= 0 is active:", active.size, "from t =", active.min() * params.dt, "s to",
      active.max() * params.dt, "s")
design = ql.LoopingDesign()
in_loop = (active * params.dt >= design.t_start) & (active * params.dt <= design.t_start + design.duration)
print("of which inside the loop phase:", int(in_loop.sum()), "| in the hover before/after it:", int((~in_loop).sum()))
# largest multiplier of the hard bound at the knots the controls influence (k >= 2): the soft penalty must exceed it
max_multiplier = np.abs(bounded.state_bound_multipliers[2:, 2]).max()
print(f"largest |multiplier| of p_y >= 0 (k >= 2): {max_multiplier:.1f}")

# %% tags=["nbval-ignore-output"]
fig = viz.plot_plan(bounded, problem, params, title="Bonus: optimal looping with $p_y \\geq 0$",
                    label="plan, $p_y \\geq 0$")
viz.save_figure(fig, "bonus_states_controls", FIG)
viz.show_figure(fig)

# %% tags=["nbval-ignore-output"]
fig = viz.plot_path({"plan, unconstrained": free.states, "plan, $p_y \\geq 0$": bounded.states},
                    reference=problem.x_ref, reference_label="geometric reference", min_altitude=0.0,
                    title="Paths with and without the altitude constraint")
viz.save_figure(fig, "bonus_paths", FIG)
viz.show_figure(fig)

# %% [markdown]
# ## The robust altitude bound of the MPC
#
# The simulator adds a push $w$, $|w_{v_y}| \le \bar w = 1$ m/s, to the velocity right after the Euler step.
# The next position $p_{y,1} = p_y + \Delta t\, v_y$ is already fixed by the measured state; the one after,
# $p_{y,2} = p_{y,1} + \Delta t\,(v_{y,1} + w)$, is the first that the thrust can act on, but a push moves it
# by up to $\Delta t\,\bar w$ before any thrust can answer. So every predicted knot that a push can reach gets
# the bound $p_{y,k} \ge y_{\min} + b_k$ with the back-off
# $$
# b(m) = \Delta t \sum_{l=0}^{m-1} \max\Bigl(0,\ \bar w - \Delta t \sum_{i<l} a_r(i)\Bigr),
# $$
# $m$ steps after the first knot a push can hit: the velocity error left after $l$ corrective steps,
# integrated. The corrective acceleration $a_r(l)$ is read off the plan where the bound can bite (the knots
# near the ground), for the worst push the model allows: the push also adds up to 1 rad/s to $\omega$, so
# part of the thrust (a differential $D$) must stop the rotation first, and until it has, the body may be
# tilted by up to $\varepsilon$ from the plan's attitude, which costs vertical thrust
# ($\cos(|\theta^\star| + \varepsilon)$ instead of $\cos\theta^\star$). `quadrotor_lib.course.tightening` derives
# $a_r(l)$, picks $D$ and checks that the recovery ends before the next push; a test flies that recovery
# from every knot near the ground under every corner of the push box and finds it within $b(m)$. In hover a
# 1 m/s push costs $b = \Delta t\,\bar w = 4$ cm; where the plan leaves the loop near the ground, tilted and
# with one rotor near its limit, the ramp is longer (printed below). Below we also fly the nominal bound
# ($\bar w = 0$), which dips below the ground, and the back-off derived for half the pushes.
# The plan itself stays the hard $p_y \ge 0$ optimum; the MPC flies a few centimetres above it where it
# touches the ground.

# %%
mpc = ql.MPCController(bounded, params, min_altitude=0.0)   # pushes default to the course's PushModel
print("push model:", mpc.pushes)
h = mpc.headroom
print(f"headroom a_r(0) = {h.acceleration[0]:.2f} m/s^2, lowest {h.acceleration.min():.2f} m/s^2 "
      f"(hover: {2 * params.u_max / params.mass - params.gravity:.1f}); differential D = {h.differential:.2f} N, "
      f"attitude error up to {h.attitude_error:.2f} rad, recovered in {h.recovery_steps} steps")
print("back-off b(m), m = 0..5 [m]:", np.round(mpc.backoff[:6], 4))
print("tightened bound at step 0, knots 0..4 [m]:", np.round(mpc.altitude_bound(0)[:5], 4))
steps = int(round(10.0 / params.dt))
calm = ql.fly(np.zeros(6), mpc, steps, params=params)
calm_low = calm.states[:, 2].min()
print(f"undisturbed: min altitude {viz.format_fixed(1e3 * calm_low, 1e-3)} mm (>= -1e-6 m: {calm_low >= -1e-6})")
SEED = 0
pushed = ql.fly(np.zeros(6), mpc, steps, pushes=ql.PushModel.course(params), seed=SEED, params=params)
t = pushed.t
mb = ql.loop_metrics(pushed.states, mpc.reference_states[: steps + 1])
print(f"with pushes (seed {SEED}): completed {mb.completed}, "
      f"min altitude {viz.format_fixed(1e3 * mb.min_altitude, 1e-3)} mm, "
      f"max tracking error {mb.max_tracking_error:.3f} m, "
      f"thrusts in [{pushed.controls.min():.2f}, {pushed.controls.max():.2f}] N")

# %% [markdown]
# Near the ground the MPC flies about one back-off above the plan (the first push comes right after step 0):

# %% tags=["nbval-ignore-output"]
nominal = ql.MPCController(bounded, params, min_altitude=0.0, pushes=ql.PushModel(bound=(0.0, 0.0, 0.0)))
half = ql.MPCController(bounded, params, min_altitude=0.0, pushes=ql.PushModel.course(params).scaled(0.5))
runs = {"robust back-off": mpc, "back-off for half the pushes": half, "nominal bound (b = 0)": nominal}
flights = {k: ql.fly(np.zeros(6), c, steps, pushes=ql.PushModel.course(params), seed=SEED, params=params)
           for k, c in runs.items()}
fig, ax = plt.subplots(figsize=(6.4, 2.9), layout="constrained")
ax.plot(t, bounded.states[:, 2], "k--", label="plan (hard $p_y \\geq 0$)")
for k, f in flights.items():
    ax.plot(t, f.states[:, 2], label=f"MPC, {k}: min {viz.format_fixed(1e3 * f.states[:, 2].min(), 0.1)} mm")
ax.axhline(0.0, color="0.5", linewidth=0.8)
ax.set(xlabel="time $t$ [s]", ylabel="altitude $p_y$ [m]", ylim=(-0.05, 0.15))
fig.legend(*ax.get_legend_handles_labels(), loc="outside upper center", ncols=2, fontsize=8)  # off the data
viz.save_figure(fig, "bonus_altitude_zoom", FIG)
viz.show_figure(fig)

# %% tags=["nbval-ignore-output"]
push_times = t[ql.push_steps(steps, params) + 1]
fig = viz.plot_states_controls(t, pushed.states, pushed.controls, reference=mpc.reference_states[: steps + 1],
                               reference_label="plan",
                               u_ref=mpc.reference_controls[:steps], params=params, push_times=push_times,
                               title="Bonus: MPC with robust $p_y \\geq 0$ under pushes (seed 0)",
                               label="MPC (RTI)", pushes=pushed.pushes)
viz.save_figure(fig, "bonus_mpc_states_controls", FIG)
viz.show_figure(fig)

# %% [markdown]
# The animation plays in real time around the loop and four times faster once the plan hovers again
# after it, where the MPC only catches the pushes (the time label says so).

# %%
# the GIF shown below, and the smaller copy the PDF embeds (its frames unpacked when the report is built)
report_frames = viz.save_animations(pushed.states, pushed.controls, FIG / "bonus_mpc.gif",
                                         FIG / "bonus_frames.gif", title="Bonus: MPC with $p_y \\geq 0$ and pushes",
                                         max_frames=60, dt=params.dt, params=params,
                                         reference=mpc.reference_states[: steps + 1], reference_label="plan",
                                         fps_max=12.5)

# %% [markdown]
# ![Bonus: MPC with p_y >= 0 and pushes](../figures/bonus_mpc.gif)

# %% tags=["nbval-ignore-output"]
fig = viz.filmstrip(pushed.states, pushed.controls, params=params, reference=mpc.reference_states[: steps + 1],
                    reference_label="plan",
                    window=(0.8, 4.0), title="Bonus: robust $p_y \\geq 0$, pushes, $0.8 \\leq t \\leq 4$ s")
viz.save_figure(fig, "bonus_filmstrip", FIG)
viz.show_figure(fig)

# %% [markdown]
# ## Over many seeds
#
# Eight seeds here (the benchmark flies 1000): the lowest altitude of each closed-loop run.

# %%
records = robustness_study(bounded, range(1, 9), processes=2, min_altitude=0.0)
lowest = min(r.min_altitude for r in records)
print("completed:", sum(r.completed for r in records), "of", len(records),
      f"| lowest altitude {viz.format_fixed(1e3 * lowest, 1e-3)} mm")

# %%
slack_penalty = ql.MPCSettings().slack_penalty
mf = ql.loop_metrics(free.states, problem.x_ref)
mbd = ql.loop_metrics(bounded.states, problem.x_ref)
_ = viz.write_macros(FIG / "bonus_macros.tex", {
    "BonusFreeMinAlt": f"{mf.min_altitude:.3f}",
    "BonusPlanMinAlt": viz.format_fixed(1e3 * mbd.min_altitude, 1e-3),
    "BonusPlanCost": f"{bounded.cost:.2f}",
    "BonusFreeCost": f"{free.cost:.2f}",
    "BonusPlanIterations": bounded.iterations,
    "BonusActiveKnots": active.size,
    "BonusUndisturbedMinAlt": viz.format_fixed(1e3 * calm.states[:, 2].min(), 1e-3),
    "BonusPushMinAlt": viz.format_fixed(1e3 * mb.min_altitude, 1e-3),
    "BonusNominalPushMinAlt": viz.format_fixed(1e3 * flights["nominal bound (b = 0)"].states[:, 2].min(), 1e-3),
    "BonusBackoffCm": f"{100 * mpc.backoff[1]:.0f}",
    "BonusPushCompleted": "yes" if mb.completed else "no",
    "BonusActiveLoopKnots": int(in_loop.sum()),
    "BonusActiveHoverKnots": int((~in_loop).sum()),
    "BonusMaxMultiplier": f"{max_multiplier:.1f}",
    "BonusSlackPenalty": f"{slack_penalty:.0e}",
    "BonusHalfPushMinAlt": viz.format_fixed(1e3 * flights["back-off for half the pushes"].states[:, 2].min(), 1e-3),
    **report_frames.macros("Bonus", poster_step=MID_LOOP),  # the animation; its poster: mid-loop
    "BonusNotebookRuns": len(records),
    "BonusArHover": f"{2 * params.u_max / params.mass - params.gravity:.1f}",
    "BonusAr": f"{mpc.recovery:.2f}",
    "BonusDifferential": f"{mpc.headroom.differential:.2f}",
    "BonusAttitudeError": f"{mpc.headroom.attitude_error:.2f}",
    "BonusBackoffFirst": f"{mpc.backoff[1]:.2f}",
    "BonusBackoff": f"{mpc.backoff[-1]:.3f}",
    "BonusNotebookLowest": viz.format_fixed(1e3 * lowest, 1e-3),
}, header="notebooks/bonus_positive_altitude.ipynb")

# %% [markdown]
# ## Conclusion
#
# As a hard constraint, $p_y \ge 0$ costs the optimal looping little: the SQP converges in as many
# iterations as without it, the cost rises slightly, and the path that used to dip below the ground at
# the bottom of the loop now rides on $p_y = 0$ there. In closed loop the bound must be tightened: a push
# on $v_y$ moves the next-but-one position by up to $\Delta t\,\bar w = 4$ cm before any thrust can act, so
# the nominal soft bound dips below the ground. With the back-off derived from the push bound (on $v_y$ and
# on $\omega$, whose push costs vertical thrust while the rotation is stopped) the MPC flies a few centimetres
# above the plan near the ground and keeps $p_y \ge 0$ at every step, with and without pushes, while still
# completing the loop; when a QP fails, its fallback flies the recovery the back-off assumes.
