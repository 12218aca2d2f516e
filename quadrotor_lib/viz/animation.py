r"""Animating a quadrotor trajectory: :func:`animate_robot`.

It returns a :class:`~matplotlib.animation.FuncAnimation` playing in real time (subsampled to
at most ``fps_max`` frames per second) except in hover phases, which play faster and are marked
(:mod:`~quadrotor_lib.viz.frames`); each frame moves the same artists (the trail, the time label
and a :class:`~quadrotor_lib.viz.body.QuadrotorGlyph`). :mod:`~quadrotor_lib.viz.movie` plays and
saves it.
"""

from __future__ import annotations

import matplotlib.animation as manimation
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.artist import Artist

from ..course.model import NU, NX, PX, PY, QuadrotorParams, check_params
from .arrays import check_time_major, positions
from .body import THRUST_ARROW_ARMS, QuadrotorGlyph, scene_limits
from .frames import animation_frames, hover_mask
from .style import COLORS, SCENE_REFERENCE_STYLE, freeze_layout, plane_axes, style_context

__all__ = ["animate_robot"]


def animate_robot(
    x: np.ndarray,
    u: np.ndarray | None = None,
    *,
    dt: float | None = None,
    params: QuadrotorParams | None = None,
    reference: np.ndarray | None = None,
    fps_max: float = 25.0,
    show_trail: bool = True,
    title: str | None = None,
    hover_speedup: int = 4,
    body_scale: float = 1.0,
    figsize: tuple[float, float] | None = None,
    dpi: float = 100,
    t0: float = 0.0,
    reference_label: str = "reference",
) -> manimation.FuncAnimation:
    """Animate a quadrotor trajectory, in real time except in hover phases.

    Parameters
    ----------
    x : ndarray, shape (T+1, 6)
        States, time-major (pass the course simulator's ``(6, T+1)`` output as ``z.T``).
    u : ndarray, shape (T, 2), optional
        Rotor thrusts, drawn as arrows (control ``k`` at frame ``k``, the last one held).
    dt : float, optional
        Time between states in s; default ``params.dt``.
    params : QuadrotorParams, optional
        Arm length, thrust bound and default ``dt``.
    reference : ndarray, shape (N+1, 6) or (N+1, 2), optional
        Reference states or positions, dashed; they also define the hover phases.
    fps_max : float
        Largest frame rate: every ``ceil(1 / (fps_max * dt))``-th state is shown (the
        last state always), so the frame period is at least ``1 / fps_max`` and playback
        is in real time.
    show_trail : bool
        Draw the path flown so far.
    title : str, optional
        Axes title.
    hover_speedup : int
        Playback speed-up of the hover phases (where the reference, or without one the
        trajectory, stands still for a second or more, see
        :func:`~quadrotor_lib.viz.frames.hover_mask`); the time label reads e.g.
        "hover, 4× speed" there. 1 plays everything in real time.
    body_scale : float
        Exaggeration of the drawn body (see :func:`~quadrotor_lib.viz.body.draw_quadrotor`).
    figsize : tuple of float, optional
        Figure size in inches; default about 6 in wide with the data's aspect ratio.
    dpi : float
        Figure resolution (frames of ``to_jshtml`` and the GIF are rendered at it).
    reference_label : str
        Legend entry of ``reference`` (e.g. "plan" when the reference is a plan).
    t0 : float
        Time of the first state in s, for the time label.

    Returns
    -------
    FuncAnimation
        Display with :func:`show_animation` in Jupyter, or save with :func:`save_gif` /
        :func:`save_mp4`. Its figure is a pyplot figure (``plt.show()`` plays it in an
        interactive backend); :func:`show_animation` closes it, so call that in the same
        notebook cell to avoid a static copy of the figure below the player.

    Raises
    ------
    ValueError
        If an array is not time-major, ``x`` is empty, or ``dt``, ``fps_max`` or
        ``hover_speedup`` is not positive.

    Examples
    --------
    >>> anim = animate_robot(x, u, reference=x_ref)  # doctest: +SKIP
    >>> save_gif(anim, "figures/looping.gif")  # doctest: +SKIP
    """
    p = check_params(params)
    X = check_time_major(x, NX, "x")
    if len(X) < 1:
        raise ValueError("x must hold at least one state")
    U = None if u is None else check_time_major(u, NU, "u")
    step_dt = p.dt if dt is None else float(dt)
    R = None if reference is None else positions(reference, "reference")
    track = X if reference is None else np.asarray(reference, dtype=float)[: len(X)]
    hover = np.zeros(len(X), dtype=bool)
    if hover_speedup > 1 and np.isfinite(step_dt) and step_dt > 0:
        hover[: len(track)] = hover_mask(track, step_dt)
    frames, fast, stride = animation_frames(len(X), step_dt, fps_max, hover, hover_speedup)
    fast_at = dict(zip(frames.tolist(), fast.tolist(), strict=True))

    pos = X[:, [PX, PY]]
    u_peak = float(np.nanmax(U, initial=0.0)) / p.u_max if U is not None and U.size and p.u_max > 0 else 0.0
    reach = p.arm * body_scale * 1.3 + THRUST_ARROW_ARMS * p.arm * min(max(u_peak, 0.0), 1.0)
    lo, hi = scene_limits([pos] + ([R] if R is not None else []), reach)
    if figsize is None:
        aspect = float(np.clip((hi[1] - lo[1]) / (hi[0] - lo[0]), 0.4, 2.0))
        figsize = (6.0, 5.2 * aspect + (0.9 if title else 0.6))

    with style_context(10.0):
        fig, ax = plt.subplots(figsize=figsize, dpi=dpi, layout="constrained")
        if R is not None:
            ax.plot(R[:, 0], R[:, 1], **SCENE_REFERENCE_STYLE, label=reference_label, zorder=2)
        (trail,) = ax.plot([], [], color=COLORS[0], linewidth=1.6, label="flown path" if show_trail else None,
                           zorder=3)
        plane_axes(ax, lo, hi)
        if title:
            ax.set_title(title)
        if R is not None or show_trail:
            ax.legend(loc="upper right")
        time_text = ax.text(0.02, 0.97, "", transform=ax.transAxes, ha="left", va="top", fontsize=10,
                            bbox={"boxstyle": "round,pad=0.25", "facecolor": "white", "edgecolor": "0.8",
                                  "alpha": 0.9})
        # lay the figure out once on the first frame, then freeze it: running the
        # constrained layout on every frame would double the rendering time
        glyph = QuadrotorGlyph(ax, X[0], None if U is None or len(U) == 0 else U[0], p, body_scale=body_scale)
        freeze_layout(fig)

    def update(k: int) -> list[Artist]:
        if show_trail:
            trail.set_data(pos[: k + 1, 0], pos[: k + 1, 1])
        control = None if U is None or len(U) == 0 else U[min(k, len(U) - 1)]
        label = f"$t$ = {t0 + k * step_dt:5.2f} s"
        time_text.set_text(label + f"\nhover, {int(hover_speedup)}× speed" if fast_at.get(k) else label)
        return [trail, time_text, *glyph.update(X[k], control)]

    return manimation.FuncAnimation(
        fig, update, frames=frames.tolist(), interval=1e3 * stride * step_dt, blit=False, repeat=True,
        cache_frame_data=False,
    )
