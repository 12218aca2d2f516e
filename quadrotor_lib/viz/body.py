r"""The quadrotor glyph: body, propellers and thrust arrows at one state.

The body is drawn from its state :math:`[p_x, v_x, p_y, v_y, \theta, \omega]` in the
conventions of :mod:`quadrotor_lib.course.model`: the arm points along :math:`(\cos\theta,
\sin\theta)`, rotor 1 sits at :math:`+r` along it and rotor 2 at :math:`-r` (so that
:math:`I\dot\omega = r(u_1 - u_2)`), and both thrusts act along :math:`(-\sin\theta,
\cos\theta)`. Each rotor gets a propeller raised a little along the thrust direction
and an arrow whose length is proportional to :math:`u_i / u_{\max}`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from matplotlib.patches import Ellipse, FancyArrowPatch

from ..course.model import NU, NX, PX, PY, THETA, QuadrotorParams, check_params
from .style import BODY_COLOR, THRUST_COLOR

__all__ = ["THRUST_ARROW_ARMS", "QuadrotorGlyph", "draw_quadrotor", "scene_limits"]

#: Length of a full-thrust (``u = u_max``) arrow in multiples of the arm length.
THRUST_ARROW_ARMS = 4.0


def _pose(state: Any) -> tuple[float, float, float]:
    s = np.asarray(state, dtype=float).ravel()
    if s.size == NX:
        return float(s[PX]), float(s[PY]), float(s[THETA])
    if s.size == 3:
        return float(s[0]), float(s[1]), float(s[2])
    raise ValueError(f"state must be [px, vx, py, vy, theta, omega] or [px, py, theta], got shape {np.shape(state)}")


def draw_quadrotor(
    ax: Axes,
    state: np.ndarray,
    control: np.ndarray | None = None,
    params: QuadrotorParams | None = None,
    *,
    scale: float = 1.0,
    color: Any = BODY_COLOR,
    alpha: float = 1.0,
    body_scale: float = 1.0,
    thrust_color: Any = THRUST_COLOR,
    thrust_length: float | None = None,
    linewidth: float = 3.0,
    zorder: float = 4.0,
) -> list[Artist]:
    """Draw the quadrotor body, propellers and thrust arrows at one state.

    Parameters
    ----------
    ax : Axes
        Axes with equal aspect in m.
    state : array_like, shape (6,) or (3,)
        Full state :math:`[p_x, v_x, p_y, v_y, \\theta, \\omega]` or the pose
        :math:`[p_x, p_y, \\theta]`.
    control : array_like, shape (2,), optional
        Rotor thrusts :math:`[u_1, u_2]`; no arrows without it.
    params : QuadrotorParams, optional
        Source of the arm length :math:`r` and of ``u_max``.
    scale : float
        Size of the whole drawing (body, propellers and arrows) relative to the real
        quadrotor; at 1 the body is ``2 * params.arm`` long.
    color : color
        Colour of body and propellers.
    alpha : float
        Opacity of everything drawn.
    body_scale : float
        Extra factor on the body and propellers only (not on the arrow lengths), to
        exaggerate a small body in a large plot. The body half-length is
        ``params.arm * scale * body_scale``.
    thrust_color : color
        Colour of the thrust arrows.
    thrust_length : float, optional
        Arrow length in plot units at ``u = u_max``; default ``4 * params.arm * scale``.
        Negative thrusts draw no arrow.
    linewidth : float
        Line width of the body in points.
    zorder : float
        Drawing order of the body (propellers and arrows are drawn just above).

    Returns
    -------
    list of Artist
        The artists added to ``ax``: body line, two masts, two propeller ellipses and two
        thrust arrows (an arrow is invisible where its thrust is not positive);
        :class:`QuadrotorGlyph` moves them to another state.

    Raises
    ------
    ValueError
        If ``state`` has neither 6 nor 3 entries or ``control`` not 2.
    """
    glyph = QuadrotorGlyph(ax, state, control, params, scale=scale, color=color, alpha=alpha, body_scale=body_scale,
                           thrust_color=thrust_color, thrust_length=thrust_length, linewidth=linewidth, zorder=zorder)
    return glyph.artists


class QuadrotorGlyph:
    """The artists of :func:`draw_quadrotor` (same parameters), added to ``ax`` at ``state`` and moved by
    :meth:`update`."""

    def __init__(self, ax: Axes, state: np.ndarray, control: np.ndarray | None = None,
                 params: QuadrotorParams | None = None, *, scale: float = 1.0,
                 color: Any = BODY_COLOR, alpha: float = 1.0, body_scale: float = 1.0, thrust_color: Any = THRUST_COLOR,
                 thrust_length: float | None = None, linewidth: float = 3.0, zorder: float = 4.0) -> None:
        p = check_params(params)
        self.half = p.arm * scale * body_scale
        self.mast = 0.22 * self.half
        self.full = THRUST_ARROW_ARMS * p.arm * scale if thrust_length is None else float(thrust_length)
        self.u_max = p.u_max if p.u_max > 0 else 1.0
        self.body = Line2D([], [], color=color, alpha=alpha, linewidth=linewidth, solid_capstyle="round",
                           zorder=zorder)
        self.stems = [Line2D([], [], color=color, alpha=alpha, linewidth=0.5 * linewidth, solid_capstyle="butt",
                             zorder=zorder) for _ in range(2)]  # rotor 1 at +r along the arm, rotor 2 at -r
        self.props = [Ellipse((0.0, 0.0), width=0.9 * self.half, height=0.16 * self.half, facecolor=color,
                              edgecolor=color, alpha=0.55 * alpha, linewidth=0.6, zorder=zorder + 0.1)
                      for _ in range(2)]
        self.arrows = [FancyArrowPatch((0.0, 0.0), (0.0, 0.0), arrowstyle="-|>", mutation_scale=9.0, shrinkA=0.0,
                                       shrinkB=0.0, linewidth=1.3, color=thrust_color, alpha=alpha,
                                       zorder=zorder + 0.2) for _ in range(2)]
        self.artists: list[Artist] = [self.body, self.stems[0], self.props[0], self.stems[1], self.props[1],
                                      *self.arrows]
        self.update(state, control)  # placed before they are added, so the data limits hold the glyph
        for artist in self.artists:
            if isinstance(artist, Line2D):
                ax.add_line(artist)
            else:
                ax.add_patch(artist)

    def update(self, state: np.ndarray, control: np.ndarray | None = None) -> list[Artist]:
        """Move the glyph to ``state`` with the thrusts ``control`` (no arrows without it); returns its artists."""
        px, py, theta = _pose(state)
        half, mast = self.half, self.mast
        arm = np.array([math.cos(theta), math.sin(theta)])
        up = np.array([-math.sin(theta), math.cos(theta)])
        center = np.array([px, py])
        self.body.set_data([px - half * arm[0], px + half * arm[0]], [py - half * arm[1], py + half * arm[1]])
        hubs = []
        for sign, stem, prop in zip((1.0, -1.0), self.stems, self.props, strict=True):
            tip = center + sign * half * arm
            hub = tip + mast * up
            hubs.append(hub)
            stem.set_data([tip[0], hub[0]], [tip[1], hub[1]])
            prop.set_center(tuple(hub))
            prop.set_angle(math.degrees(theta))
        u = None if control is None else np.asarray(control, dtype=float).ravel()
        if u is not None and u.size != NU:
            raise ValueError(f"control must have {NU} entries, got shape {np.shape(control)}")
        for k, (hub, arrow) in enumerate(zip(hubs, self.arrows, strict=True)):
            length = np.nan if u is None else self.full * u[k] / self.u_max
            shown = bool(np.isfinite(length) and length > 1e-9)
            arrow.set_visible(shown)
            start = hub + 0.5 * mast * up
            arrow.set_positions(tuple(start), tuple(start + (length if shown else 0.0) * up))
        return self.artists


def scene_limits(points: Sequence[np.ndarray], pad: float) -> tuple[np.ndarray, np.ndarray]:
    """Lower-left and upper-right corners of a view holding all ``points`` with a margin.

    Parameters
    ----------
    points : sequence of ndarray, each shape (T, 2)
        Positions to show (non-finite rows are ignored).
    pad : float
        Margin in m around them (e.g. the reach of the body and its arrows), plus 5 % of
        the larger extent.

    Returns
    -------
    (ndarray, ndarray)
        ``lo`` and ``hi``, each shape (2,).
    """
    allp = np.concatenate([p_ for p_ in points if len(p_)])
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = float(np.max(hi - lo))
    margin = pad + 0.05 * span
    return lo - margin, hi + margin
