"""Independent reference solvers for the benchmark: IPOPT (CasADi) and SciPy's SLSQP.

Both rebuild the NLP from the public attributes of an
:class:`~quadrotor_lib.engine.ocp.OptimalControlProblem` (horizon, x0, weights, references,
bounds). The quadrotor dynamics are written again here in CasADi symbols from
:class:`~quadrotor_lib.course.model.QuadrotorParams`, so IPOPT checks our model code too.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import minimize

from quadrotor_lib.course.model import QuadrotorParams
from quadrotor_lib.engine.ocp import OptimalControlProblem


@dataclass
class ReferenceResult:
    states: np.ndarray
    controls: np.ndarray
    cost: float
    iterations: int
    solve_time: float
    success: bool
    status: str
    costates: np.ndarray | None = None


def casadi_euler(params: QuadrotorParams):
    """CasADi function ``F(x, u)`` of the Euler step of the course quadrotor."""
    x = ca.SX.sym("x", 6)
    u = ca.SX.sym("u", 2)
    p = params
    thrust = u[0] + u[1]
    f = ca.vertcat(
        x[1],
        -thrust * ca.sin(x[4]) / p.mass,
        x[3],
        thrust * ca.cos(x[4]) / p.mass - p.gravity,
        x[5],
        p.arm * (u[0] - u[1]) / p.inertia,
    )
    return ca.Function("F", [x, u], [x + p.dt * f])


IPOPT_TOL = 1e-10  # IPOPT's tol in the reference solves (its default barrier start)


class IpoptOCP:
    """The OCP as a CasADi SX NLP solved by IPOPT (MUMPS), built once, solved many times.

    Parameters that change between solves (x0, references) are NLP parameters, so a
    receding-horizon loop reuses the same compiled solver.
    """

    def __init__(self, problem: OptimalControlProblem, params: QuadrotorParams | ca.Function, print_level: int = 0,
                 tol: float = IPOPT_TOL, warm_start: bool = False, options: dict | None = None):
        N, nx, nu = problem.horizon, problem.nx, problem.nu
        self.N, self.nx, self.nu = N, nx, nu
        # the quadrotor from its parameters, or any system given as a CasADi F(x, u)
        F = params if isinstance(params, ca.Function) else casadi_euler(params)
        X = ca.SX.sym("X", nx, N + 1)
        U = ca.SX.sym("U", nu, N)
        x0 = ca.SX.sym("x0", nx)
        xr = ca.SX.sym("xr", nx, N + 1)
        ur = ca.SX.sym("ur", nu, N)
        Q, R, QN = (ca.DM(m) for m in (problem.Q, problem.R, problem.Q_terminal))
        J = 0
        g = [X[:, 0] - x0]
        for k in range(N):
            dx = X[:, k] - xr[:, k]
            du = U[:, k] - ur[:, k]
            J += ca.mtimes([dx.T, Q, dx]) + ca.mtimes([du.T, R, du])
            g.append(X[:, k + 1] - F(X[:, k], U[:, k]))
        dN = X[:, N] - xr[:, N]
        J += ca.mtimes([dN.T, QN, dN])
        # decision vector ordered like ours: [x0, u0, x1, u1, ..., xN]
        w = ca.vertcat(*[ca.vertcat(X[:, k], U[:, k]) for k in range(N)], X[:, N])
        xl, xh = problem.state_bounds()
        ul, uh = problem.control_bounds()
        soft = problem.state_bound_penalty is not None
        if soft:
            raise ValueError("IpoptOCP supports hard state bounds only")
        self.lbw = np.concatenate([np.concatenate([xl[k], ul[k]]) for k in range(N)] + [xl[N]])
        self.ubw = np.concatenate([np.concatenate([xh[k], uh[k]]) for k in range(N)] + [xh[N]])
        pvec = ca.vertcat(x0, ca.vec(xr), ca.vec(ur))
        opts = {"ipopt.print_level": print_level, "print_time": False, "ipopt.tol": tol,
                "ipopt.linear_solver": "mumps", "ipopt.sb": "yes"}
        opts.update({f"ipopt.{k}": v for k, v in (options or {}).items()})  # further IPOPT options
        if warm_start:
            opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-6,
                         "ipopt.warm_start_mult_bound_push": 1e-6, "ipopt.mu_init": 1e-4})
        self.solver = ca.nlpsol("ipopt_ocp", "ipopt", {"x": w, "f": J, "g": ca.vertcat(*g), "p": pvec}, opts)
        self.n_g = (N + 1) * nx
        self.lam_x = None
        self.lam_g = None

    def pack(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        return np.concatenate([np.concatenate([X[k], U[k]]) for k in range(self.N)] + [X[self.N]])

    def unpack(self, w: np.ndarray):
        ns = self.nx + self.nu
        body = w[: self.N * ns].reshape(self.N, ns)
        X = np.vstack([body[:, : self.nx], w[self.N * ns :][None]])
        return X, body[:, self.nx :]

    def solve(self, x0, x_ref, u_ref, x_guess, u_guess, warm_multipliers: bool = False) -> ReferenceResult:
        # ca.vec stacks columns, i.e. the rows of our (time, state) arrays one after another
        p = np.concatenate([x0, np.ravel(x_ref), np.ravel(u_ref)])
        args = dict(x0=self.pack(x_guess, u_guess), p=p, lbx=self.lbw, ubx=self.ubw, lbg=0.0, ubg=0.0)
        if warm_multipliers and self.lam_x is not None:
            args.update(lam_x0=self.lam_x, lam_g0=self.lam_g)
        t0 = time.perf_counter()
        sol = self.solver(**args)
        elapsed = time.perf_counter() - t0
        stats = self.solver.stats()
        self.lam_x, self.lam_g = sol["lam_x"], sol["lam_g"]
        X, U = self.unpack(np.asarray(sol["x"]).ravel())
        return ReferenceResult(X, U, float(sol["f"]), int(stats.get("iter_count", -1)), elapsed,
                               bool(stats["success"]), str(stats["return_status"]),
                               np.asarray(sol["lam_g"]).reshape(-1, self.nx))


def solve_ipopt(problem: OptimalControlProblem, params: QuadrotorParams, x_guess, u_guess, **kw) -> ReferenceResult:
    """Build and solve once (the build time is not counted in ``solve_time``)."""
    nlp = IpoptOCP(problem, params, **kw)
    return nlp.solve(problem.x0, problem.x_ref, problem.u_ref, x_guess, u_guess)


def solve_slsqp(problem: OptimalControlProblem, x_guess, u_guess, maxiter: int = 1000) -> ReferenceResult:
    """The whole NLP handed to ``scipy.optimize.minimize(method="SLSQP")`` (dense, as in course reports).

    Analytic gradients of the cost and the dynamics Jacobian are supplied, which is already
    kinder to SLSQP than the usual finite-difference approach.
    """
    N, nx, nu = problem.horizon, problem.nx, problem.nu
    nw = (N + 1) * nx + N * nu

    def split(v):
        return v[: (N + 1) * nx].reshape(N + 1, nx), v[(N + 1) * nx :].reshape(N, nu)

    def cost(v):
        X, U = split(v)
        return problem.tracking_cost(X, U)

    def grad(v):
        X, U = split(v)
        gx = 2 * (X - problem.x_ref) @ problem.Q
        gx[-1] = 2 * (X[-1] - problem.x_ref[-1]) @ problem.Q_terminal
        return np.concatenate([gx.ravel(), (2 * (U - problem.u_ref) @ problem.R).ravel()])

    def eq(v):
        X, U = split(v)
        return problem.dynamics_defects(X, U).ravel()

    def eq_jac(v):
        X, U = split(v)
        A, B = problem.dynamics_jacobians(X[:-1], U)
        J = np.zeros(((N + 1) * nx, nw))
        J[:nx, :nx] = np.eye(nx)
        for k in range(N):
            r = slice((k + 1) * nx, (k + 2) * nx)
            J[r, (k + 1) * nx : (k + 2) * nx] = np.eye(nx)
            J[r, k * nx : (k + 1) * nx] = -A[k]
            J[r, (N + 1) * nx + k * nu : (N + 1) * nx + (k + 1) * nu] = -B[k]
        return J

    xl, xh = problem.state_bounds()
    ul, uh = problem.control_bounds()
    lo = np.concatenate([xl.ravel(), ul.ravel()])
    hi = np.concatenate([xh.ravel(), uh.ravel()])
    bounds = [(a if np.isfinite(a) else None, b if np.isfinite(b) else None) for a, b in zip(lo, hi, strict=True)]
    v0 = np.concatenate([np.asarray(x_guess).ravel(), np.asarray(u_guess).ravel()])
    t0 = time.perf_counter()
    res = minimize(cost, v0, jac=grad, method="SLSQP", bounds=bounds,
                   constraints=[{"type": "eq", "fun": eq, "jac": eq_jac}],
                   options={"maxiter": maxiter, "ftol": 1e-12})
    elapsed = time.perf_counter() - t0
    X, U = split(res.x)
    return ReferenceResult(X, U, float(res.fun), int(res.nit), elapsed, bool(res.success), str(res.message))
