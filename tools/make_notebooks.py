# ruff: noqa: E501
"""Write the three notebooks' sources (cells only, no outputs). Run once; `make notebooks` executes them."""

import sys
from pathlib import Path

import nbformat as nbf

HERE = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "notebooks"


def md(s):
    return nbf.v4.new_markdown_cell(s.strip())


def code(s):
    return nbf.v4.new_code_cell(s.strip())


def mpc_media_cells(prefix, anim_title, film_title):
    """Animation (GIF) and filmstrip cells of a closed-loop run held in z, u, mpc, steps."""
    return [
        code(f"""
# NBVAL_IGNORE_OUTPUT
anim = animation.animate_robot(z, u, dt=params.dt, params=params, reference=mpc.reference_states[: steps + 1],
                               fps_max=12.5, title="{anim_title}")
animation.save_gif(anim, FIG / "{prefix}_mpc.gif")
plt.close("all")
display(Image(filename=str(FIG / "{prefix}_mpc.gif")))
"""),
        code(f"""
# NBVAL_IGNORE_OUTPUT
fig = animation.filmstrip(z, u, params=params, reference=mpc.reference_states[: steps + 1], window=(0.8, 4.0),
                          title="{film_title}")
plotting.save_figure(fig, "{prefix}_filmstrip", FIG)
plt.show()
"""),
    ]


SETUP = """
# NBVAL_IGNORE_OUTPUT
%matplotlib inline
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Image, display

import quadrotor_lib as ql
from quadrotor_lib import animation, plotting
from quadrotor_lib.export import write_macros

FIG = Path("../figures")
FIG.mkdir(exist_ok=True)
params = ql.QuadrotorParams()  # course values: m=0.5, I=0.1, r=0.15, g=9.81, dt=0.04, 0 <= u <= 10
params
"""

part1 = [
    md(r"""
# Part 1 — Trajectory optimization of a looping with our own SQP

The planar quadrotor of the course has state $x = [p_x, v_x, p_y, v_y, \theta, \omega]$ and
control $u = [u_1, u_2]$ (the two rotor thrusts). This notebook discretizes the dynamics,
designs a cost whose optimum is a **looping** (one vertical circle with a full $2\pi$ body
rotation), solves it over $N = 250$ steps (10 s) with the SQP solver of `quadrotor_lib`,
and plots the result. All algorithms live in the library; the notebook only calls, plots
and explains.
"""),
    code(SETUP),
    md(r"""
## Model and discretization

Continuous dynamics:
$$
\dot p_x = v_x,\quad m\,\dot v_x = -(u_1+u_2)\sin\theta,\quad
\dot p_y = v_y,\quad m\,\dot v_y = (u_1+u_2)\cos\theta - m g,\quad
\dot\theta = \omega,\quad I\,\dot\omega = r\,(u_1-u_2).
$$
Explicit Euler with step $\Delta t$ gives the discrete model $x_{k+1} = F(x_k,u_k) = x_k + \Delta t\, f(x_k,u_k)$:
$$
\begin{aligned}
p_{x,k+1} &= p_{x,k} + \Delta t\, v_{x,k}, &
v_{x,k+1} &= v_{x,k} - \tfrac{\Delta t}{m}(u_{1,k}+u_{2,k})\sin\theta_k,\\
p_{y,k+1} &= p_{y,k} + \Delta t\, v_{y,k}, &
v_{y,k+1} &= v_{y,k} + \Delta t\left(\tfrac{u_{1,k}+u_{2,k}}{m}\cos\theta_k - g\right),\\
\theta_{k+1} &= \theta_k + \Delta t\, \omega_k, &
\omega_{k+1} &= \omega_k + \tfrac{\Delta t\, r}{I}(u_{1,k}-u_{2,k}).
\end{aligned}
$$
`quadrotor_lib.model` implements $F$, its Jacobians $A_k = \partial F/\partial x$, $B_k = \partial F/\partial u$
and its second derivatives, vectorized over the whole trajectory (the tests check them against finite differences).
"""),
    md(r"""
## Cost design

The reference is a circle of radius $R$ centred at $(0, R)$, travelled by the angle $\varphi(t)$:
$\bar p_x = R\sin\varphi$, $\bar p_y = R(1-\cos\varphi)$, with $\varphi$ rising from $0$ to $2\pi$
along a quintic smooth step between $t_0$ and $t_0+T$ (hover before and after). The reference body
angle is $\bar\theta = \varphi$, so the thrust direction $(-\sin\theta, \cos\theta)$ points to the
centre, *into* the loop: following it means turning the body through a full $2\pi$. Velocities and
rate are the derivatives of this path; the reference thrust is hover, $\bar u = mg/2$.

$$
J = \sum_{k=0}^{N-1} \left[(x_k-\bar x_k)^\top Q (x_k-\bar x_k) + (u_k-\bar u_k)^\top R (u_k-\bar u_k)\right]
  + (x_N-\bar x_N)^\top Q_N (x_N-\bar x_N),
$$
subject to $x_0 = 0$, $x_{k+1} = F(x_k,u_k)$ and $0 \le u_{i,k} \le 10$. This reference is not
dynamically feasible (gravity and the tangential acceleration tilt the thrust away from the centre),
so the optimizer really has to trade position, angle and thrust; the strong terminal weight makes it
end hovering at the origin.
"""),
    code("""
design = ql.LoopingDesign()
problem = ql.looping_problem(params, horizon=250, design=design)
print(design)
print("Q   =", np.diag(design.Q))
print("R   =", np.diag(design.R))
print("Q_N =", np.diag(design.Q_terminal))
print("N =", problem.horizon, " horizon length =", problem.horizon * params.dt, "s")
"""),
    md(r"""
## SQP solve

Each SQP iteration solves a sparse QP (exact Lagrangian Hessian with a curvature safeguard,
linearized dynamics, thrust bounds) with **Clarabel through `qpsolvers`**, then a backtracking
line search on an exact L1 merit function. Convergence is declared on KKT measures: primal
infeasibility $\le 10^{-8}$ and stationarity $\le 10^{-6}$. The initial guess is the
differentially flat trajectory of the reference path (it already loops).
"""),
    code("""
result = ql.solve_looping(params, horizon=250, design=design)
print(result.status, "-", result.message)
print("iterations:", result.iterations)
print(f"cost: {result.cost:.6f}")
print(f"primal infeasibility: {result.primal_infeasibility:.1e}  (tolerance 1e-8)")
print(f"stationarity below 1e-6: {result.stationarity <= 1e-6}")
"""),
    code("""
# NBVAL_IGNORE_OUTPUT
print(f"solve time: {1e3 * result.solve_time:.1f} ms")
print({k: f"{1e3 * v:.1f} ms" for k, v in result.time_breakdown().items()})
"""),
    code("""
# NBVAL_IGNORE_OUTPUT
fig = plotting.plot_convergence(result, title="SQP convergence (N = 250)")
plotting.save_figure(fig, "part1_convergence", FIG)
plt.show()
"""),
    md("## States and controls against time"),
    code("""
# NBVAL_IGNORE_OUTPUT
t = np.arange(problem.horizon + 1) * params.dt
fig = plotting.plot_states_controls(t, result.states, result.controls, reference=problem.x_ref,
                                    u_ref=problem.u_ref, params=params, title="Part 1: optimal looping",
                                    label="SQP optimum")
plotting.save_figure(fig, "part1_states_controls", FIG)
plt.show()
"""),
    code("""
# NBVAL_IGNORE_OUTPUT
fig = plotting.plot_path({"SQP optimum": result.states}, reference=problem.x_ref, title="Path in the plane")
plotting.save_figure(fig, "part1_path", FIG)
plt.show()
"""),
    md("## Animation and filmstrip"),
    code("""
# NBVAL_IGNORE_OUTPUT
anim = animation.animate_robot(result.states, result.controls, dt=params.dt, params=params,
                               reference=problem.x_ref, fps_max=12.5, title="Part 1: optimal looping")
animation.save_gif(anim, FIG / "part1_looping.gif")
plt.close("all")
display(Image(filename=str(FIG / "part1_looping.gif")))
"""),
    code("""
# NBVAL_IGNORE_OUTPUT
fig = animation.filmstrip(result.states, result.controls, params=params, reference=problem.x_ref,
                          title="Part 1: snapshots of the looping")
plotting.save_figure(fig, "part1_filmstrip", FIG)
plt.show()
"""),
    md("## Loop metrics"),
    code("""
m = ql.loop_metrics(result.states, problem.x_ref)
residual = np.abs(problem.dynamics_defects(result.states, result.controls)).max()
print(f"body rotation: {m.rotation:.4f} rad (2 pi = {2 * np.pi:.4f})")
print(f"final position error: {m.final_position_error:.2e} m")
print(f"min altitude: {m.min_altitude:.4f} m")
print(f"max distance to the time-synchronised reference: {m.max_tracking_error:.4f} m")
print(f"thrust range: [{result.controls.min():.3f}, {result.controls.max():.3f}] N")
print(f"max Euler residual: {residual:.1e}")
print("loop completed:", m.completed)
_ = write_macros(FIG / "part1_macros.tex", {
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
"""),
    md(r"""
The optimum turns the body through $2\pi$ while flying the circle, ends hovering at the origin,
keeps both thrusts strictly inside $[0, 10]$ N and satisfies the Euler dynamics to solver precision.
It dips slightly below $p_y = 0$ at the bottom: the Bonus notebook adds the constraint $p_y \ge 0$.
"""),
]

part2 = [
    md(r"""
# Part 2 — Model predictive control of the looping under random pushes

A receding-horizon controller built on the Part-1 machinery tracks the Part-1 optimal trajectory
on the course simulator, which pushes the quadrotor every second (uniform draws in $[-1,1]$ added
to $v_x$, $v_y$ and $\omega$).
"""),
    code(SETUP),
    md(r"""
## MPC design

At each control step $i$, from the measured state $\hat x$, the controller solves
$$
\min_{x,u} \sum_{k=0}^{N-1} \|x_k - x^\star_{i+k}\|^2_{Q} + \|u_k - u^\star_{i+k}\|^2_{R} + \|x_N - x^\star_{i+N}\|^2_{Q_N}
\quad\text{s.t.}\quad x_0 = \hat x,\; x_{k+1} = F(x_k,u_k),\; 0 \le u_k \le 10,
$$
with horizon $N = 50$ (2 s), where $(x^\star, u^\star)$ is the Part-1 **optimal trajectory** (dynamically
feasible, so without pushes the MPC reproduces it exactly), held at the final hover past its end. The
control law applies the first control $u_0$ of the solution.

* **Warm start:** the previous solution (states, controls, costates) shifted by one step.
* **Real-time iteration (RTI):** one SQP iteration — one sparse QP solved by Clarabel — per step, with
  the Gauss-Newton Hessian (convex, nearly exact when tracking a feasible plan). `mode="sqp"` iterates to
  convergence instead.
* **Fallback:** if a QP fails, the next control of the shifted previous plan is applied and counted;
  the returned control is always finite and inside the thrust bounds.
"""),
    code("""
plan = ql.solve_looping(params)          # Part-1 optimal trajectory
mpc = ql.MPCController(params, horizon=50, mode="rti", plan=plan)
print("plan:", plan.status, "| MPC horizon:", mpc.horizon, "steps =", mpc.horizon * params.dt, "s")
print("Q =", np.diag(mpc.problem.Q), " R =", np.diag(mpc.problem.R), " Q_N = ", mpc.weights.terminal_scale, "Q")
"""),
    md("## A 10 s run with a random push every second (seed 0)"),
    code("""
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
"""),
    code("""
# NBVAL_IGNORE_OUTPUT
s = mpc.stats.summary()
print(f"solve time per step: median {1e3 * s['median_solve_time']:.2f} ms, "
      f"p99 {1e3 * s['p99_solve_time']:.2f} ms, max {1e3 * s['max_solve_time']:.2f} ms "
      f"(control period {1e3 * params.dt:.0f} ms)")
fig = plotting.plot_solve_times({"RTI (Clarabel)": np.array(mpc.stats.solve_time)}, period=params.dt)
plt.show()
"""),
    code("""
# NBVAL_IGNORE_OUTPUT
fig = plotting.plot_states_controls(t, z, u, reference=mpc.reference_states[: steps + 1],
                                    u_ref=mpc.reference_controls[:steps], params=params,
                                    push_times=push_times, title="Part 2: MPC under random pushes (seed 0)",
                                    label="MPC (RTI)")
plotting.save_figure(fig, "part2_states_controls", FIG)
plt.show()
"""),
    *mpc_media_cells("part2", "Part 2: MPC with pushes", "Part 2: MPC with pushes, t = 0.8-4 s"),
    md(r"""
## A short robustness study

The same disturbed 10 s run for a few seeds (the 100-seed study is in `benchmarks/`). A loop counts
as completed when the body turns at least $2\pi - 0.3$ rad and the path comes back within 0.3 m of
the start afterwards.
"""),
    code("""
from quadrotor_lib.robustness import robustness_study, summarize
records = robustness_study(seeds=range(1, 9), processes=2, plan=plan)
for r in records:
    print(f"seed {r.seed}: completed {r.completed}, rotation {r.rotation:.2f} rad, "
          f"closure {r.closure_error:.3f} m, max error {r.max_tracking_error:.3f} m, failures {r.qp_failures}")
summary = summarize(records)
print(f"completion rate: {summary['completion_rate']:.0%}")
_ = write_macros(FIG / "part2_macros.tex", {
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
"""),
]

bonus = [
    md(r"""
# Bonus — The looping with a positive altitude

Same looping from the origin, now with the state constraint $p_y \ge 0$ on every knot:
**hard** in the trajectory optimization, **soft** (exact L1 penalty) in the MPC, because after
a push the next predicted states may be unable to satisfy it whatever the controller does, and
a hard constraint would then make the QP infeasible exactly when control matters most.
"""),
    code(SETUP),
    md(r"""
## Trajectory optimization with $p_y \ge 0$ (hard)

The bound enters every SQP subproblem as linear inequality rows; the multipliers show where it is active.
"""),
    code("""
free = ql.solve_looping(params)
bounded = ql.solve_looping(params, min_altitude=0.0)
problem = ql.looping_problem(params, min_altitude=0.0)
for name, r in (("unconstrained", free), ("p_y >= 0", bounded)):
    mm = ql.loop_metrics(r.states, problem.x_ref)
    print(f"{name:14s} status {r.status}, iterations {r.iterations}, cost {r.cost:.3f}, "
          f"rotation {mm.rotation:.4f} rad, min altitude {mm.min_altitude:.4f} m")
active = np.flatnonzero(bounded.state_bound_multipliers[:, 2] < -1e-8)
print("knots where p_y >= 0 is active:", active.size, "from t =", active.min() * params.dt, "s to", active.max() * params.dt, "s")
"""),
    code("""
# NBVAL_IGNORE_OUTPUT
t = np.arange(problem.horizon + 1) * params.dt
fig = plotting.plot_states_controls(t, bounded.states, bounded.controls, reference=problem.x_ref,
                                    u_ref=problem.u_ref, params=params, title="Bonus: optimal looping with p_y >= 0",
                                    label="SQP optimum, p_y >= 0")
plotting.save_figure(fig, "bonus_states_controls", FIG)
plt.show()
"""),
    code("""
# NBVAL_IGNORE_OUTPUT
fig = plotting.plot_path({"unconstrained": free.states, "p_y >= 0": bounded.states}, reference=problem.x_ref,
                         min_altitude=0.0, title="Paths with and without the altitude constraint")
plotting.save_figure(fig, "bonus_paths", FIG)
plt.show()
"""),
    md("## MPC with the soft altitude constraint, with and without pushes"),
    code("""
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
"""),
    code("""
# NBVAL_IGNORE_OUTPUT
push_times = t[ql.push_steps(steps, params) + 1]
fig = plotting.plot_states_controls(t, z, u, reference=mpc.reference_states[: steps + 1],
                                    u_ref=mpc.reference_controls[:steps], params=params, push_times=push_times,
                                    title="Bonus: MPC with soft p_y >= 0 under pushes (seed 0)", label="MPC (RTI)")
plotting.save_figure(fig, "bonus_mpc_states_controls", FIG)
plt.show()
"""),
    *mpc_media_cells("bonus", "Bonus: MPC with p_y >= 0 and pushes", "Bonus: soft p_y >= 0, pushes, t = 0.8-4 s"),
    code("""
mf = ql.loop_metrics(free.states, problem.x_ref)
mbd = ql.loop_metrics(bounded.states, problem.x_ref)
_ = write_macros(FIG / "bonus_macros.tex", {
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
print("done")
"""),
]

for name, cells in (("part1_trajectory_optimization", part1), ("part2_mpc", part2),
                    ("bonus_positive_altitude", bonus)):
    nb = nbf.v4.new_notebook()
    nb.cells = cells
    for i, cell in enumerate(nb.cells):  # stable ids, so regenerating the sources changes no id
        cell.id = f"{name.split('_')[0]}-{i:02d}"
    nb.metadata["kernelspec"] = {"display_name": "Python 3", "language": "python", "name": "python3"}
    nb.metadata["language_info"] = {"name": "python"}
    nbf.write(nb, HERE / f"{name}.ipynb")
    print("wrote", name)
