# %% [markdown]
# # Part 2 — Model predictive control of the looping under random pushes
#
# A receding-horizon controller built on the Part-1 machinery tracks the Part-1 optimal trajectory
# on the course simulator, which pushes the quadrotor every second (uniform draws in $[-1,1]$ added
# to $v_x$, $v_y$ and $\omega$).

# %% tags=["nbval-ignore-output"]
# %matplotlib inline

import numpy as np

import quadrotor_lib as ql
from quadrotor_lib import report, viz
from quadrotor_lib.course import experiments
from quadrotor_lib.course.robustness import robustness_study, summarize, sweep

FIG = viz.figures_dir()  # ../figures, or $QUADROTOR_FIGURES (make test writes to a temporary folder)
params = ql.QuadrotorParams()  # course values: m=0.5, I=0.1, r=0.15, g=9.81, dt=0.04, 0 <= u <= 10
MID_LOOP = round((ql.LoopingDesign().t_start + ql.LoopingDesign().duration / 2) / params.dt)  # mid-loop step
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
# with horizon $N = 50$ (2 s), where $(x^\star, u^\star)$ is the Part-1 **optimal trajectory** (the plan,
# dynamically feasible), held at the final hover past its end, and $Q_N$ the cost-to-go of the discrete LQR
# of the hover. The control law applies the first control $u_0$ of the solution.
#
# * **Angle invariance:** the measured angle is lifted to the branch ($\theta + 2\pi n$) nearest the reference
#   angle: a wrapped measurement gives the same thrusts, and the controller never turns an extra circle.
# * **Warm start:** the previous solution shifted by one step and its active bounds, from which the QP's
#   active-set solve starts (one KKT solve on most steps; then interior point, then Clarabel).
# * **Real-time iteration (RTI):** one SQP iteration (one sparse QP) per step, Gauss-Newton Hessian (convex);
#   `mode="sqp"` iterates to convergence instead.
# * **Recovery mode:** while the position error exceeds 0.5 m (until below 0.25 m), attitude weights 5 times
#   larger (below, "Hard pushes").
# * **Fallback:** after a failed QP, the next control of the shifted previous plan; the control is always finite
#   and inside the thrust bounds.

# %%
plan = ql.solve_looping(params)          # Part-1 optimal trajectory: the plan the MPC tracks
mpc = ql.MPCController(plan, params, horizon=50, mode="rti")
print("plan:", plan.status, "| MPC horizon:", mpc.horizon, "steps =", mpc.horizon * params.dt, "s")
print("Q =", np.diag(mpc.problem.Q), " R =", np.diag(mpc.problem.R), " Q_N:", mpc.weights.terminal)

# %% [markdown]
# ## A 10 s run with a random push every second (seed 0)

# %%
SEED = 0
steps = int(round(10.0 / params.dt))
t, z, u = ql.simulate(np.zeros(6), mpc, steps, disturbance=True, seed=SEED, params=params)  # the course call
flight = ql.Flight.from_course(t, z, u)  # time-major (T+1, 6) and (T, 2), as the rest of the library
# the same run through ql.fly, which also records the pushes (Delta v_x, Delta v_y, Delta omega)
pushes = ql.PushModel.course(params)
flight = ql.fly(np.zeros(6), ql.MPCController(plan, params, horizon=50, mode="rti"), steps, pushes=pushes,
                seed=SEED, params=params)
print("ql.fly reproduces the course call bit for bit:", np.array_equal(flight.states, z.T))
push_times = t[ql.push_steps(steps, params) + 1]
m = ql.loop_metrics(flight.states, mpc.reference_states[: steps + 1])
print(f"loop completed: {m.completed}  rotation {m.rotation:.3f} rad, closure {m.closure_error:.3f} m")
print(f"final position error: {m.final_position_error:.3f} m")
print(f"max / RMS tracking error: {m.max_tracking_error:.3f} / {m.rms_tracking_error:.3f} m")
print(f"thrust range: [{u.min():.3f}, {u.max():.3f}] N, finite: {np.isfinite(u).all()}")
print("QP failures:", mpc.stats.failures)
course_steps = int(np.sum(mpc.stats.recovering))
print("steps in recovery mode (position error above 0.5 m):", course_steps)

# %% tags=["nbval-ignore-output"]
s = mpc.stats.summary()
print(f"solve time per step: median {1e3 * s['median_solve_time']:.2f} ms, "
      f"p99 {1e3 * s['p99_solve_time']:.2f} ms, max {1e3 * s['max_solve_time']:.2f} ms "
      f"(control period {1e3 * params.dt:.0f} ms)")
print("steps that called Clarabel:", sum(n > 0 for n in mpc.stats.backend_solves), "of", len(mpc.stats.backend_solves))
fig = viz.plot_solve_times({"RTI": np.array(mpc.stats.solve_time)}, period=params.dt)
viz.show_figure(fig)

# %% tags=["nbval-ignore-output"]
fig = viz.plot_states_controls(t, flight.states, flight.controls, reference=mpc.reference_states[: steps + 1],
                               reference_label="plan",
                               u_ref=mpc.reference_controls[:steps], params=params,
                               push_times=push_times, title="Part 2: MPC under random pushes (seed 0)",
                               label="MPC (RTI)", pushes=flight.pushes)
viz.save_and_show(fig, "part2_states_controls", FIG)

# %% [markdown]
# The course simulator returns state-major arrays (`z` (6, T+1), `u` (2, T)); `Flight.from_course` converts
# them once to the library's time-major ones. The animation plays in real time around the loop and four
# times faster in the hover after it (the time label says so).

# %%
# the GIF shown below, and the smaller copy the PDF embeds (its frames unpacked when the report is built)
report_frames = viz.save_animations(flight.states, flight.controls, FIG / "part2_mpc.gif",
                                         FIG / "part2_frames.gif", title="Part 2: MPC with pushes", max_frames=60,
                                         dt=params.dt, params=params, reference=mpc.reference_states[: steps + 1],
                                         reference_label="plan", fps_max=12.5)

# %% [markdown]
# ![Part 2: MPC with pushes](../figures/part2_mpc.gif)

# %% tags=["nbval-ignore-output"]
fig = viz.filmstrip(flight.states, flight.controls, params=params, reference=mpc.reference_states[: steps + 1],
                    reference_label="plan",
                    window=(0.8, 4.0), title="Part 2: MPC with pushes, $0.8 \\leq t \\leq 4$ s")
viz.save_and_show(fig, "part2_filmstrip", FIG)

# %% [markdown]
# ## Without pushes the MPC flies the plan
#
# The plan is dynamically feasible, so the undisturbed closed loop should reproduce it up to the QP
# tolerance; and the same pushes applied to the plan replayed open loop (no feedback) show what the
# feedback buys.

# %%
calm = ql.fly(np.zeros(6), ql.MPCController(plan, params), steps, params=params)
calm_dev = np.abs(calm.states - plan.states).max()
calm_du = np.abs(calm.controls - plan.controls).max()
print(f"undisturbed MPC vs plan: max state deviation {viz.format_bound(calm_dev, 1e-6)}, "
      f"max thrust deviation {viz.format_bound(calm_du, 1e-6)} N")
open_loop = ql.fly(np.zeros(6), lambda zz, k: plan.controls[min(k, len(plan.controls) - 1)], steps,
                   pushes=pushes, seed=SEED, params=params)
mo = ql.loop_metrics(open_loop.states, mpc.reference_states[: steps + 1])
print(f"open loop under the same pushes: completed {mo.completed}, rotation {mo.rotation:.2f} rad, "
      f"final position error {mo.final_position_error:.2f} m, max error {mo.max_tracking_error:.2f} m")

# %% tags=["nbval-ignore-output"]
fig = viz.plot_path({"plan": plan.states, "MPC, no pushes": calm.states, "MPC, pushes (seed 0)": flight.states,
                     "plan open loop, same pushes": open_loop.states}, figsize=(3.4, 3.5),
                    title="Feedback against pushes")
fig.axes[0].set(xlim=(-1.6, 1.6), ylim=(-0.8, 2.6))  # the open-loop path leaves this frame
fig.axes[0].legend(loc="upper right", fontsize=8)
viz.save_and_show(fig, "part2_overlay", FIG)

# %% [markdown]
# ## The control law: a time-varying affine state feedback
#
# With RTI the controller solves one QP linearized at the shifted previous prediction $(\bar x, \bar u)$.
# Where no thrust bound is active that QP is linear-quadratic, so to first order
# $u_i = \bar u_0 + k_0 + K_0 (\hat x - \bar x_0)$, with $K_0$ from the backward Riccati recursion on the
# linearization and the weights solved at that step (`course.analysis.riccati_gains`, checked against finite
# differences of the controller's output). $K_0$ at every step, in the collective ($u_1+u_2$) and
# differential ($u_1-u_2$) thrust:

# %%
gains = experiments.record_gains(plan, params, steps, pushes=pushes, seed=SEED)
collective, differential = gains.collective, gains.differential
print("same flight as above:", np.array_equal(gains.flight.states, flight.states))
print("steps with a thrust on a bound:", int(gains.saturated.sum()), "of", steps)
for k in (10, 50, 62, 80, 200):
    print(f"t = {k * params.dt:.2f} s: collective gain on (p_y, v_y) = {np.round(collective[k, [2, 3]], 2)}, "
          f"differential gain on (p_x, theta, omega) = {np.round(differential[k, [0, 4, 5]], 2)}")

# %% tags=["nbval-ignore-output"]
fig = viz.plot_gains(t[:-1], gains)
viz.save_and_show(fig, "part2_gains", FIG)

# %% [markdown]
# ## Thrust chatter after large pushes: mostly the cost's choice, partly the single RTI step
#
# Right after some pushes the thrusts jump between the bounds. Jumps of more than half the thrust range, RTI
# against the SQP-mode MPC iterated to convergence (without its time budget, so the count does not depend on
# the machine's load), same seed: the converged MPC jumps too, so most of the chatter is what the cost asks
# for (fast recovery, cheap thrust); the rest is the price of a single QP per step.

# %%
unbudgeted = ql.SQPOptions(hessian="gauss-newton", max_iterations=20)  # no max_time: deterministic
converged = ql.fly(np.zeros(6), ql.MPCController(plan, params, mode="sqp", sqp_options=unbudgeted), steps,
                   pushes=pushes, seed=SEED, params=params)
print("thrust jumps larger than half the range: RTI", experiments.thrust_jumps(flight.controls, params),
      "| converged SQP", experiments.thrust_jumps(converged.controls, params))
print(f"largest thrust difference RTI vs converged: {np.abs(flight.controls - converged.controls).max():.2f} N")

# %% [markdown]
# ## The same flight with a wrapped attitude measurement
#
# A real attitude estimate reports $\theta$ wrapped to $[-\pi, \pi)$. `ql.WrappedAngle(mpc)` feeds the
# controller exactly that; `ql.fly` is the same simulator loop, time-major, with the same pushes.

# %%
wrapped = ql.fly(np.zeros(6), ql.WrappedAngle(mpc), steps, pushes=ql.PushModel.course(params), seed=SEED,
                 params=params)
mw = ql.loop_metrics(wrapped.states, mpc.reference_states[: steps + 1])
print(f"wrapped measurement: loop completed {mw.completed}, rotation {mw.rotation:.3f} rad")
wrapped_du = np.abs(wrapped.controls - flight.controls).max()
print(f"largest thrust difference to the raw-angle run: {viz.format_bound(wrapped_du, 1e-9)} N")
# the same wrapped measurement fed to a controller that does not lift it: it turns extra circles
unlifted = ql.fly(np.zeros(6), ql.WrappedAngle(ql.MPCController(plan, params, lift_angle=False)), steps,
                  pushes=ql.PushModel.course(params), seed=SEED, params=params)
mu = ql.loop_metrics(unlifted.states, mpc.reference_states[: steps + 1])
print(f"wrapped, not lifted: rotation {mu.rotation:.1f} rad ({mu.rotation / (2 * np.pi):.1f} turns), "
      f"lowest altitude {mu.min_altitude:.2f} m")

# %% [markdown]
# ## Hard pushes: attitude first when far off (the recovery mode)
#
# The tracking weights put the position ten times above the attitude. Far from the reference that cost asks
# for large tilts; a tilted body's thrust no longer holds the altitude, the differential thrust left cannot
# stop the rotation in time, and the flight swings off by metres (the converged SQP and $N = 100$ do the same:
# it is this cost's optimum). So the attitude weights are 5 times larger while the position error exceeds
# 0.5 m, until it is back below 0.25 m (`ql.RecoveryMode`; `recovery_mode=None` switches it off). Below,
# pushes 2.5 times the course's, on the seed whose tracking-only run dips deepest among the benchmark's 150
# (`benchmarks/bench_excursions.py` compares the two on those seeds and on 150 others).

# %%
hard = experiments.recovery_comparison(plan, params, steps, seed=69, scale=2.5)
fig = viz.plot_recovery(hard)
viz.save_and_show(fig, "part2_recovery", FIG)
deep_trk, deep_rec = hard.deepest
print(f"deepest point: tracking weights only {deep_trk:.2f} m, with the recovery mode {deep_rec:.2f} m "
      f"({hard.recovering.sum()} of {steps} steps in recovery mode)")
print(f"the course run above (seed {SEED}): {course_steps} steps in recovery mode")

# %% [markdown]
# ## A short robustness study
#
# The same run for a few seeds (1000 in `benchmarks/`). A loop is **completed** when the body turns at least
# $2\pi - 0.3$ rad and the path then comes back within 0.3 m of the start; a flight is **settled** when it
# *ends* within 0.3 m of the start and 0.3 rad of one turn (a push at 9 s can leave a completed loop unsettled).

# %%
records = robustness_study(plan, range(1, 9), processes=2)
for r in records:
    print(f"seed {r.seed}: completed {r.completed}, settled {r.settled}, rotation {r.rotation:.2f} rad, "
          f"closure {r.closure_error:.3f} m, max error {r.max_tracking_error:.3f} m, failures {r.qp_failures}")
summary = summarize(records)
print(f"completion rate: {summary['completion_rate']:.0%}")
_ = report.part2_outputs(FIG, mpc, flight, seed=SEED, plan=plan, gains=gains, hard=hard, study=records,
                         runs={"calm": calm, "open_loop": open_loop, "converged": converged, "wrapped": wrapped,
                               "unlifted": unlifted}, frames=report_frames, poster_step=MID_LOOP, pushes=pushes,
                         course_recovery_steps=course_steps, params=params)  # part2_macros.tex: the report's numbers

# %% [markdown]
# ## Harder pushes
#
# `push_scale` $s$ makes the push uniform in $[-s, s]$. Eight seeds per scale (150 in the benchmark): loops
# completed, flights settled, the deepest point; and the altitude lost after the push before the lowest point
# against the least *any* controller could lose from that state (upright, full thrust at once): above the
# diagonal is the controller's share, not physics.

# %% tags=["nbval-ignore-output"]
scales = (1.0, 1.5, 2.0, 2.5)
harder = sweep(plan, range(8), push_scale=scales, processes=2)
fig = viz.plot_push_sweep(harder, scales)
viz.show_figure(fig)

# %% [markdown]
# ## Conclusion
#
# One real-time iteration per control step is enough: the MPC completes the looping through a push every
# second, thrusts inside $[0, 10]$ N, no QP failure, solve times far below the 40 ms period. The pushes cost
# tracking accuracy (tens of centimetres at the worst), not the manoeuvre. Under pushes several times larger,
# the recovery mode keeps the flights closer to the start. The 1000-seed studies and the comparison with an
# IPOPT NMPC are in `benchmarks/` and the report.
