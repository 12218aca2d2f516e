"""The course's quadrotor Euler step written out by hand, with the course values typed here on purpose (not
read from the library): the independent reference the model and Part-1 tests compare the library against."""

from __future__ import annotations

import numpy as np

M, INERTIA, ARM, G, DT, U_MIN, U_MAX = 0.5, 0.1, 0.15, 9.81, 0.04, 0.0, 10.0


def course_euler(X, U, m=M, inertia=INERTIA, r=ARM, g=G, dt=DT):
    """Euler step of the course quadrotor on rows: ``X`` (N, 6), ``U`` (N, 2) -> (N, 6)."""
    X, U = np.atleast_2d(np.asarray(X, dtype=float)), np.atleast_2d(np.asarray(U, dtype=float))
    px, vx, py, vy, th, om = X.T
    u1, u2 = U.T
    return np.column_stack([
        px + dt * vx,
        vx - dt * (u1 + u2) * np.sin(th) / m,
        py + dt * vy,
        vy + dt * ((u1 + u2) * np.cos(th) / m - g),
        th + dt * om,
        om + dt * r * (u1 - u2) / inertia,
    ])
