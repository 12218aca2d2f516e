# %% [markdown]
# # Bonus — The looping with a positive altitude
#
# Same looping from the origin, now with the state constraint $p_y \ge 0$ on every knot: **hard** in
# the trajectory optimization, and in the MPC a **robust soft** bound: tightened by a back-off derived
# from the push bound, so that the closed-loop altitude stays $\ge 0$ under the course pushes, and soft
# (exact L1 penalty) on top, so that the QP stays feasible after any push.

# %% tags=["nbval-ignore-output"]
# %matplotlib inline

import numpy as np

import quadrotor_lib as ql
from quadrotor_lib import report, viz
from quadrotor_lib.course.experiments import bound_activity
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
activity = bound_activity(bounded, params, ql.LoopingDesign())
active, in_loop = activity.knots, activity.in_loop
print("knots where p_y >= 0 is active:", active.size, "from t =", active.min() * params.dt, "s to",
      active.max() * params.dt, "s")
print("of which inside the loop phase:", int(in_loop.sum()), "| in the hover before/after it:", int((~in_loop).sum()))
# largest multiplier of the hard bound at the knots the controls influence (k >= 2): the soft penalty must exceed it
print(f"largest |multiplier| of p_y >= 0 (k >= 2): {activity.max_multiplier:.1f}")

# %% tags=["nbval-ignore-output"]
fig = viz.plot_plan(bounded, problem, params, title="Bonus: optimal looping with $p_y \\geq 0$",
                    label="plan, $p_y \\geq 0$")
viz.save_and_show(fig, "bonus_states_controls", FIG)

# %% tags=["nbval-ignore-output"]
fig = viz.plot_path({"plan, unconstrained": free.states, "plan, $p_y \\geq 0$": bounded.states},
                    reference=problem.x_ref, reference_label="geometric reference", min_altitude=0.0,
                    title="Paths with and without the altitude constraint")
viz.save_and_show(fig, "bonus_paths", FIG)

# %% [markdown]
# ## The robust altitude bound of the MPC
#
# The simulator adds a push $w$, $|w_{v_y}| \le \bar w = 1$ m/s, to the velocity after the Euler step. The
# next position $p_{y,1} = p_y + \Delta t\, v_y$ is fixed by the measured state; the one after,
# $p_{y,2} = p_{y,1} + \Delta t\,(v_{y,1} + w)$, moves by up to $\Delta t\,\bar w$ before any thrust can
# answer. So every predicted knot a push can reach gets the bound $p_{y,k} \ge y_{\min} + b_k$, the back-off
# $$
# b(m) = \Delta t \sum_{l=0}^{m-1} \max\Bigl(0,\ \bar w - \Delta t \sum_{i<l} a_r(i)\Bigr),
# $$
# $m$ steps after the first knot a push can hit: the velocity error left after $l$ corrective steps,
# integrated. The corrective acceleration $a_r(l)$ is read off the plan's knots near the ground for the worst
# push: it also adds up to 1 rad/s to $\omega$, so a differential thrust $D$ must stop the rotation first, and
# until it has the body may be tilted by up to $\varepsilon$ more than planned, which costs vertical thrust.
# `quadrotor_lib.course.tightening` derives $a_r(l)$ and $D$ (the report gives the derivation); a test flies
# that recovery from every knot near the ground under every corner of the push box. In hover a push costs
# $b = \Delta t\,\bar w = 4$ cm; where the plan leaves the loop near the ground the ramp is longer. Below also
# the nominal bound ($\bar w = 0$), which dips below the ground, and the back-off for half the push bound.
#
# The controller does not assume *when* the pushes come: at most one per second, at instants it does not know
# (`PushModel.course(known_instants=False)`, the default), so the ramp starts at knot 2 at every step.
# `pushes=ql.PushModel.course(params)` would tighten only the knots the course's schedule can hit: it tracks
# the plan a little more closely when the pushes do come on the course's schedule, and goes below the ground
# when they come at another phase (`benchmarks/bench_push_phases.py`; the report quantifies both).
#
# The derivation reads the headroom off the plan, so it assumes that the prediction near the ground keeps the
# plan's attitude. A push that throws the flight far off the plan starts the recovery mode (as in Part 2); with
# the altitude bound its attitude weights are 20 times the tracking ones (`RecoveryMode.bounded_attitude_scale`,
# 5 in Part 2), so the attitude outweighs the position and the body turns upright before it flies back.

# %%
mpc = ql.MPCController(bounded, params, min_altitude=0.0)   # pushes: the course's bound, instants unknown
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
# Near the ground the MPC flies about one back-off above the plan (a push may come at any step):

# %% tags=["nbval-ignore-output"]
nominal = ql.MPCController(bounded, params, min_altitude=0.0, pushes=ql.PushModel(bound=(0.0, 0.0, 0.0)))
half = ql.MPCController(bounded, params, min_altitude=0.0, pushes=mpc.pushes.scaled(0.5))
runs = {"robust back-off": mpc, "back-off for half the push bound": half, "nominal bound (b = 0)": nominal}
flights = {k: ql.fly(np.zeros(6), c, steps, pushes=ql.PushModel.course(params), seed=SEED, params=params)
           for k, c in runs.items()}
fig = viz.plot_altitudes(t, bounded.states[:, 2], flights, plan_label="plan (hard $p_y \\geq 0$)")
viz.save_and_show(fig, "bonus_altitude_zoom", FIG)

# %% tags=["nbval-ignore-output"]
push_times = t[ql.push_steps(steps, params) + 1]
fig = viz.plot_states_controls(t, pushed.states, pushed.controls, reference=mpc.reference_states[: steps + 1],
                               reference_label="plan",
                               u_ref=mpc.reference_controls[:steps], params=params, push_times=push_times,
                               title="Bonus: MPC with robust $p_y \\geq 0$ under pushes (seed 0)",
                               label="MPC (RTI)", pushes=pushed.pushes)
viz.save_and_show(fig, "bonus_mpc_states_controls", FIG)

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
viz.save_and_show(fig, "bonus_filmstrip", FIG)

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
_ = report.bonus_outputs(FIG, free, bounded, problem, mpc=mpc, activity=activity,
                         flights={**flights, "calm": calm, "pushed": pushed}, study=records, frames=report_frames,
                         poster_step=MID_LOOP, params=params)  # bonus_macros.tex: the report's numbers

# %% [markdown]
# ## Conclusion
#
# As a hard constraint, $p_y \ge 0$ costs the optimal looping little: as many SQP iterations, a slightly higher
# cost, and the path that dipped below the ground now rides on $p_y = 0$ there. In closed loop the bound must be
# tightened: the nominal soft bound dips below the ground. With the back-off derived from the push bound the
# MPC flies a few centimetres above the plan near the ground and keeps $p_y \ge 0$ at every step, with and
# without pushes, while still completing the loop.
