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

import matplotlib.pyplot as plt
import numpy as np

import quadrotor_lib as ql
from quadrotor_lib import viz
from quadrotor_lib.course.analysis import riccati_gains, rti_linearization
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
# * **Angle invariance:** $\theta$ and $\theta + 2\pi n$ are the same attitude, so the measured angle is
#   lifted to the branch nearest the reference angle before the solve. A wrapped measurement, as an attitude
#   estimator reports it, gives the same thrusts, and the controller never turns a full extra circle.
#
# * **Warm start:** the previous solution (states, controls, costates) shifted by one step, and the
#   bounds that were active: the QP's active-set solve starts from them (one KKT solve on most
#   steps; an interior-point method takes over when the active set does not settle, Clarabel after it).
# * **Real-time iteration (RTI):** one SQP iteration — one sparse QP — per step, with
#   the Gauss-Newton Hessian (convex; it drops only the curvature of the dynamics). `mode="sqp"` iterates to
#   convergence instead.
# * **Recovery mode:** while the position error exceeds 0.5 m (back below 0.25 m), the attitude weights
#   ($\theta$, $\omega$) are 5 times larger: attitude first, then position (below, "Hard pushes").
# * **Fallback:** if a QP fails, the next control of the shifted previous plan is applied and counted;
#   the returned control is always finite and inside the thrust bounds.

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
viz.save_figure(fig, "part2_states_controls", FIG)
viz.show_figure(fig)

# %% [markdown]
# The course simulator returns state-major arrays, `z` of shape (6, T+1) and `u` of shape (2, T); the
# library is time-major, so they are converted once, by `Flight.from_course`. The animation plays in
# real time around the loop and four times faster once the plan hovers again after it, where the MPC
# only catches the pushes (the time label says so).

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
viz.save_figure(fig, "part2_filmstrip", FIG)
viz.show_figure(fig)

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
                     "plan open loop, same pushes": open_loop.states}, figsize=(4.0, 4.2),
                    title="Feedback against pushes")
fig.axes[0].set(xlim=(-1.6, 1.6), ylim=(-0.8, 2.6))  # the open-loop path leaves this frame
fig.axes[0].legend(loc="upper right", fontsize=8)
viz.save_figure(fig, "part2_overlay", FIG)
viz.show_figure(fig)

# %% [markdown]
# ## The control law: a time-varying affine state feedback
#
# With RTI the controller solves one QP linearized at the shifted previous prediction $(\bar x, \bar u)$.
# Where no thrust bound is active that QP is linear-quadratic, so to first order
# $u_i = \bar u_0 + k_0 + K_0 (\hat x - \bar x_0)$, with $K_0$ from the backward Riccati recursion on the
# linearization (`quadrotor_lib.course.analysis.riccati_gains`; `tests/test_analysis.py` checks it against finite
# differences of the controller's output), with the weights of the problem the controller solved at that step
# (the tracking or the recovery weights). We record $K_0$ at every step of the disturbed run, in the
# collective ($u_1+u_2$) and differential ($u_1-u_2$) thrust.

# %%
gain_mpc = ql.MPCController(plan, params)
gains = []


def recording(zz, k):
    point = rti_linearization(gain_mpc, zz, k) if gain_mpc.last_result is not None else None
    u = gain_mpc(zz, k)
    solved = gain_mpc.problem  # the problem of this step: tracking or recovery weights
    gains.append(np.full((2, 6), np.nan) if point is None else
                 riccati_gains(*point, solved.Q, solved.R, solved.Q_terminal, params)[0])
    return u


gained = ql.fly(np.zeros(6), recording, steps, pushes=pushes, seed=SEED, params=params)
K0 = np.array(gains)
collective, differential = K0[:, 0] + K0[:, 1], K0[:, 0] - K0[:, 1]
saturated = np.any((gained.controls <= params.u_min + 1e-6) | (gained.controls >= params.u_max - 1e-6), axis=1)
print("same flight as above:", np.array_equal(gained.states, flight.states))
print("steps with a thrust on a bound:", int(saturated.sum()), "of", steps)
for k in (10, 50, 62, 80, 200):
    print(f"t = {k * params.dt:.2f} s: collective gain on (p_y, v_y) = {np.round(collective[k, [2, 3]], 2)}, "
          f"differential gain on (p_x, theta, omega) = {np.round(differential[k, [0, 4, 5]], 2)}")

# %% tags=["nbval-ignore-output"]
tk = t[:-1]
# one panel per unit: the gains on positions, velocities, the angle and the rate
panels = (("position gains [N/m]",
           ((collective, 0, "+", "p_x"), (collective, 2, "+", "p_y"), (differential, 0, "-", "p_x"))),
          ("velocity gains [N s/m]", ((collective, 3, "+", "v_y"), (differential, 1, "-", "v_x"))),
          ("angle gains [N/rad]", ((collective, 4, "+", "\\theta"), (differential, 4, "-", "\\theta"))),
          ("rate gain [N s/rad]", ((differential, 5, "-", "\\omega"),)))
fig, axes = plt.subplots(2, 2, figsize=(6.4, 4.6), sharex=True, layout="constrained")
for ax, (ylabel, curves) in zip(axes.flat, panels, strict=True):
    for gain, j, sign, name in curves:
        ax.plot(tk, gain[:, j], label=f"$\\partial(u_1{sign}u_2)/\\partial {name}$")
    ax.fill_between(tk, 0, 1, where=saturated, transform=ax.get_xaxis_transform(), color="0.85", step="post",
                    linewidth=0)  # shaded: a thrust on a bound
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7.5, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncols=3, frameon=False,
              handlelength=1.2, columnspacing=0.8)  # above the panel, off the data
for ax in axes[1]:
    ax.set_xlabel("time [s]")
viz.save_figure(fig, "part2_gains", FIG)
viz.show_figure(fig)

# %% [markdown]
# ## Thrust chatter after large pushes: mostly the cost's choice, partly the single RTI step
#
# Right after some pushes the thrusts jump between the bounds over consecutive steps. We count the jumps of
# more than half the thrust range between consecutive steps, for RTI and for the SQP-mode MPC
# (`mode="sqp"` iterated to convergence, here without its real-time budget so that the count does not depend
# on the machine's load) on the same seed: it jumps too,
# so most of the chatter is what the cost asks for (fast recovery, cheap thrust); the rest is the price of a
# single QP per step.

# %%
def jumps(controls):
    return int(np.sum(np.abs(np.diff(controls, axis=0)) > 0.5 * (params.u_max - params.u_min)))


unbudgeted = ql.SQPOptions(hessian="gauss-newton", max_iterations=20)  # no max_time: deterministic
converged = ql.fly(np.zeros(6), ql.MPCController(plan, params, mode="sqp", sqp_options=unbudgeted), steps,
                   pushes=pushes, seed=SEED, params=params)
print("thrust jumps larger than half the range: RTI", jumps(flight.controls), "| converged SQP",
      jumps(converged.controls))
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
# The tracking weights put the position ten times above the attitude, so that the loop is flown where the
# plan flies it. Far from the reference that cost asks for large tilts to bring the position back; the
# thrust of a tilted body no longer holds the altitude, the differential thrust left cannot stop the
# rotation in time, and the flight swings off by metres. The converged SQP and a horizon of 100 steps
# do the same, so it is the optimum of this cost, not the real-time iteration. The controller therefore
# tracks with the attitude weights 5 times larger while the position error exceeds 0.5 m, until it is
# back below 0.25 m (`ql.RecoveryMode`; `recovery_mode=None` keeps the tracking weights at every step).
# Under the course pushes the error seldom reaches 0.5 m. Below, pushes 2.5 times the course's, on the
# seed whose tracking-only run dips deepest among the benchmark's 150 seeds (`benchmarks/bench_excursions.py`
# compares the two controllers on those seeds and on 150 others).

# %%
HARD_SEED, HARD_SCALE = 69, 2.5
hard = ql.PushModel.course(params, HARD_SCALE)
with_mode = ql.MPCController(plan, params)
tracking_only = ql.MPCController(plan, params, recovery_mode=None)
hard_rec = ql.fly(np.zeros(6), with_mode, steps, pushes=hard, seed=HARD_SEED, params=params)
hard_trk = ql.fly(np.zeros(6), tracking_only, steps, pushes=hard, seed=HARD_SEED, params=params)
on = np.array(with_mode.stats.recovering)
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(6.4, 2.6), constrained_layout=True)
for f, label in ((hard_trk, "tracking weights only"), (hard_rec, "with the recovery mode")):
    ax1.plot(f.t, f.states[:, 2], label=label)
    ax2.plot(f.states[:, 0], f.states[:, 2], label=label)
low = min(hard_trk.states[:, 2].min(), hard_rec.states[:, 2].min())
ax1.fill_between(hard_rec.t[:-1], low, 0.0, where=on, step="post", color="C1", alpha=0.15,
                 label="recovery mode on")
ax1.set(xlabel="time [s]", ylabel="altitude $p_y$ [m]")
ax2.set(xlabel="$p_x$ [m]", ylabel="$p_y$ [m]", aspect="equal")
ax1.legend(fontsize=7.5, loc="lower left")
viz.save_figure(fig, "part2_recovery", FIG)
viz.show_figure(fig)
deep_trk, deep_rec = hard_trk.states[:, 2].min(), hard_rec.states[:, 2].min()
print(f"deepest point: tracking weights only {deep_trk:.2f} m, with the recovery mode {deep_rec:.2f} m "
      f"({on.sum()} of {steps} steps in recovery mode)")
print(f"the course run above (seed {SEED}): {course_steps} steps in recovery mode")

# %% [markdown]
# ## A short robustness study
#
# The same disturbed 10 s run for a few seeds (the 1000-seed study is in `benchmarks/`). A loop counts
# as **completed** when the body turns at least $2\pi - 0.3$ rad and the path comes back within 0.3 m of
# the start afterwards: a full rotation, then back to the start. Separately, a flight is **settled** when
# it *ends* within 0.3 m of the start and within 0.3 rad of one turn; the last push comes at 9 s, so a
# large one can leave a completed loop unsettled at 10 s. The plan is solved once and passed to every run.

# %%
records = robustness_study(plan, range(1, 9), processes=2)
for r in records:
    print(f"seed {r.seed}: completed {r.completed}, settled {r.settled}, rotation {r.rotation:.2f} rad, "
          f"closure {r.closure_error:.3f} m, max error {r.max_tracking_error:.3f} m, failures {r.qp_failures}")
summary = summarize(records)
print(f"completion rate: {summary['completion_rate']:.0%}")
_ = viz.write_macros(FIG / "part2_macros.tex", {
    "PartTwoSeed": SEED,
    "PartTwoRotation": f"{m.rotation:.3f}",
    "PartTwoMaxRotation": f"{m.max_rotation:.3f}",
    "PartTwoClosure": f"{m.closure_error:.2g}",
    "PartTwoMaxErr": f"{m.max_tracking_error:.3f}",
    "PartTwoRmsErr": f"{m.rms_tracking_error:.3f}",
    "PartTwoFinalErr": f"{m.final_position_error:.3f}",
    "PartTwoFailures": mpc.stats.failures,
    "PartTwoNotebookRuns": summary["runs"],
    "PartTwoNotebookRate": f"{100 * summary['completion_rate']:.0f}",
    "PartTwoCalmDev": viz.format_bound(calm_dev, 1e-6),
    "PartTwoCalmDu": viz.format_bound(calm_du, 1e-6),
    "PartTwoOpenCompleted": "yes" if mo.completed else "no",
    "PartTwoOpenFinalErr": f"{mo.final_position_error:.2f}",
    "PartTwoOpenMaxErr": f"{mo.max_tracking_error:.2f}",
    "PartTwoOpenRotation": f"{mo.rotation:.2f}",
    "PartTwoSaturatedSteps": int(saturated.sum()),
    "PartTwoSteps": steps,
    "PartTwoHoverGainPy": f"{collective[10, 2]:.1f}",
    "PartTwoHoverGainTheta": f"{differential[10, 4]:.1f}",
    "PartTwoMaxGainTheta": f"{np.nanmax(np.abs(differential[:, 4])):.1f}",
    "PartTwoRtiJumps": jumps(flight.controls),
    "PartTwoSqpJumps": jumps(converged.controls),
    "PartTwoRtiSqpMaxDu": f"{np.abs(flight.controls - converged.controls).max():.2f}",
    "PartTwoWrappedMaxDu": viz.format_bound(wrapped_du, 1e-9, ".0e"),
    **report_frames.macros("PartTwo", poster_step=MID_LOOP),  # the animation; its poster: mid-loop
    "PartTwoMinUsed": f"{flight.controls.min():.2f}",
    "MpcHorizon": mpc.horizon,
    "MpcHorizonSeconds": f"{mpc.horizon * params.dt:g}",
    "MpcQ": ", ".join(f"{q:g}" for q in mpc.weights.q),
    "MpcR": f"{mpc.weights.r[0]:g}",
    "RotationTol": f"{ql.ROTATION_TOL:g}",
    "ClosureTol": f"{ql.CLOSURE_TOL:g}",
    "PushBound": f"{pushes.bound_array[0]:g}",
    "PushPeriod": int(ql.push_steps(steps, params)[1] - ql.push_steps(steps, params)[0]),
    "PartTwoSimSeconds": f"{steps * params.dt:g}",
    "PartTwoUnliftedTurns": f"{mu.rotation / (2 * np.pi):.1f}",
    "PartTwoUnliftedMinAlt": f"{mu.min_altitude:.2f}",
    "PartTwoMaxUsed": f"{flight.controls.max():.2f}",
    "PartTwoHardSeed": HARD_SEED,
    "PartTwoHardScale": f"{HARD_SCALE:g}",
    "PartTwoHardDeepestTracking": f"{deep_trk:.2f}",
    "PartTwoHardDeepestRecovery": f"{deep_rec:.2f}",
    "PartTwoHardRecoverySteps": int(on.sum()),
    "PartTwoCourseRecoverySteps": course_steps,
    "RecoveryEnter": f"{ql.RecoveryMode().enter:g}",
    "RecoveryLeave": f"{ql.RecoveryMode().leave:g}",
    "RecoveryScale": f"{ql.RecoveryMode().attitude_scale:g}",
}, header="notebooks/part2_mpc.ipynb")

# %% [markdown]
# ## Harder pushes
#
# The course push is uniform in $[-1, 1]$; `push_scale` $s$ makes it uniform in $[-s, s]$. Eight seeds per
# scale (the benchmark uses 150): how often the loop completes and how often the flight has settled at
# 10 s, and the deepest point below the start. For each run, `drop_after_push` is the altitude lost
# after the push that precedes the lowest point, and `least_drop_after_push` the least *any* controller
# could lose from the same state (upright, both rotors at full thrust at once): what lies above the
# diagonal of the right-hand plot is the controller's share, not physics.

# %% tags=["nbval-ignore-output"]
scales = (1.0, 1.5, 2.0, 2.5)
harder = sweep(plan, range(8), push_scale=scales, processes=2)
rate = [np.mean([r.completed for r in harder if r.push_scale == s]) for s in scales]
settled = [np.mean([r.settled for r in harder if r.push_scale == s]) for s in scales]
deepest = [min(r.deepest_below_start for r in harder if r.push_scale == s) for s in scales]
fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(9.0, 2.6), constrained_layout=True)
ax1.plot(scales, 100 * np.array(rate), "o-", label="loop completed")
ax1.plot(scales, 100 * np.array(settled), "s--", label="settled at 10 s")
ax1.set(xlabel="push scale $s$", ylabel="runs [%]", ylim=(0, 105))
ax1.legend(fontsize=8)
ax2.plot(scales, deepest, "o-")
ax2.set(xlabel="push scale $s$", ylabel="deepest point below start [m]")
pushed = [r for r in harder if np.isfinite(r.drop_after_push)]
points = ax3.scatter([r.least_drop_after_push for r in pushed], [r.drop_after_push for r in pushed],
                     c=[r.push_scale for r in pushed], s=12)
fig.colorbar(points, ax=ax3, label="push scale $s$")
top = max(r.least_drop_after_push for r in pushed)
ax3.plot([0, top], [0, top], "k-", linewidth=0.8)
ax3.set(xlabel="least possible drop [m]", ylabel="drop after the push [m]")
viz.show_figure(fig)

# %% [markdown]
# ## Conclusion
#
# One real-time iteration per control step is enough: tracking the Part-1 plan, the MPC completes the
# looping through a random push every second, with thrusts always inside $[0, 10]$ N, no QP failure,
# and solve times far below the 40 ms control period. The pushes cost tracking accuracy (tens of
# centimetres at the worst moment), not the manoeuvre: every seed of the short study completes the
# loop. Under pushes several times larger, the recovery mode (attitude first while the position error is
# large) keeps the flights closer to the start than the tracking weights alone. The 1000-seed studies and
# the comparison with an IPOPT NMPC are in `benchmarks/` and the report.
