r"""Drawing and animating the planar quadrotor.

The body is drawn from its state :math:`[p_x, v_x, p_y, v_y, \theta, \omega]` in the
conventions of :mod:`quadrotor_lib.model`: the arm points along :math:`(\cos\theta,
\sin\theta)`, rotor 1 sits at :math:`+r` along it and rotor 2 at :math:`-r` (so that
:math:`I\dot\omega = r(u_1 - u_2)`), and both thrusts act along :math:`(-\sin\theta,
\cos\theta)`. Each rotor gets a propeller raised a little along the thrust direction
and an arrow whose length is proportional to :math:`u_i / u_{\max}`.

:func:`animate_robot` returns a :class:`~matplotlib.animation.FuncAnimation` playing in
real time (subsampled to at most ``fps_max`` frames per second), :func:`show_animation`
turns it into inline JavaScript HTML for Jupyter (no ffmpeg needed), :func:`save_gif`
and :func:`save_mp4` write files, and :func:`filmstrip` draws a static sequence of
snapshots for a printed report.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib as mpl
import matplotlib.animation as manimation
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Ellipse, FancyArrowPatch

from .model import NU, NX, QuadrotorParams, check_params
from .plotting import COLORS, OKABE_ITO, as_time_major, freeze_layout, state_label, style_context

__all__ = [
    "draw_quadrotor",
    "animate_robot",
    "show_animation",
    "to_jshtml",
    "save_gif",
    "save_mp4",
    "filmstrip",
]

_BODY_COLOR = "0.15"
_THRUST_COLOR = OKABE_ITO["vermillion"]
_TRAIL_COLOR = COLORS[0]
_REFERENCE_KW = {"color": "0.45", "linestyle": "--", "linewidth": 1.2}
#: Length of a full-thrust (``u = u_max``) arrow in multiples of the arm length.
_THRUST_ARROW_ARMS = 4.0
#: Colormap of the filmstrip: viridis without its pale yellow end (faint in print).
_TIME_CMAP = ListedColormap(mpl.colormaps["viridis"](np.linspace(0.0, 0.85, 256)), name="viridis_print")


def _pose(state: Any) -> tuple[float, float, float]:
    s = np.asarray(state, dtype=float).ravel()
    if s.size == NX:
        return float(s[0]), float(s[2]), float(s[4])
    if s.size == 3:
        return float(s[0]), float(s[1]), float(s[2])
    raise ValueError(f"state must be [px, vx, py, vy, theta, omega] or [px, py, theta], got shape {np.shape(state)}")


def draw_quadrotor(
    ax: Axes,
    state: np.ndarray,
    control: np.ndarray | None = None,
    params: QuadrotorParams | None = None,
    scale: float = 1.0,
    color: Any = _BODY_COLOR,
    alpha: float = 1.0,
    *,
    body_scale: float = 1.0,
    thrust_color: Any = _THRUST_COLOR,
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
        The artists added to ``ax`` (body line, two masts, two propeller ellipses and up
        to two arrows), e.g. to remove them again in an animation.
    """
    p = check_params(params)
    px, py, theta = _pose(state)
    half = p.arm * scale * body_scale
    arm = np.array([math.cos(theta), math.sin(theta)])
    up = np.array([-math.sin(theta), math.cos(theta)])
    center = np.array([px, py])
    artists: list[Artist] = []
    body = Line2D(
        [px - half * arm[0], px + half * arm[0]], [py - half * arm[1], py + half * arm[1]], color=color, alpha=alpha,
        linewidth=linewidth, solid_capstyle="round", zorder=zorder,
    )
    ax.add_line(body)
    artists.append(body)
    mast = 0.22 * half
    hubs = []
    for sign in (1.0, -1.0):  # rotor 1 at +r along the arm, rotor 2 at -r
        tip = center + sign * half * arm
        hub = tip + mast * up
        hubs.append(hub)
        stem = Line2D([tip[0], hub[0]], [tip[1], hub[1]], color=color, alpha=alpha, linewidth=0.5 * linewidth,
                      solid_capstyle="butt", zorder=zorder)
        ax.add_line(stem)
        prop = Ellipse(tuple(hub), width=0.9 * half, height=0.16 * half, angle=math.degrees(theta), facecolor=color,
                       edgecolor=color, alpha=0.55 * alpha, linewidth=0.6, zorder=zorder + 0.1)
        ax.add_patch(prop)
        artists += [stem, prop]
    if control is not None:
        u = np.asarray(control, dtype=float).ravel()
        if u.size != NU:
            raise ValueError(f"control must have {NU} entries, got shape {np.shape(control)}")
        full = _THRUST_ARROW_ARMS * p.arm * scale if thrust_length is None else float(thrust_length)
        u_max = p.u_max if p.u_max > 0 else 1.0
        for hub, ui in zip(hubs, u, strict=True):
            length = full * ui / u_max
            if not np.isfinite(length) or length <= 1e-9:
                continue
            start = hub + 0.5 * mast * up
            arrow = FancyArrowPatch(
                tuple(start), tuple(start + length * up), arrowstyle="-|>", mutation_scale=9.0, shrinkA=0.0,
                shrinkB=0.0, linewidth=1.3, color=thrust_color, alpha=alpha, zorder=zorder + 0.2,
            )
            ax.add_patch(arrow)
            artists.append(arrow)
    return artists


def _controls(u: Any) -> np.ndarray | None:
    if u is None:
        return None
    arr = np.asarray(u, dtype=float)
    if arr.ndim != 2 or NU not in arr.shape:
        raise ValueError(f"u must have shape (T, {NU}) or ({NU}, T), got {arr.shape}")
    if arr.shape[1] == NU and arr.shape[0] != NU:
        return arr
    if arr.shape[0] == NU and arr.shape[1] != NU:
        return arr.T
    return arr  # (2, 2) is ambiguous: read time-major, like the states


def _limits(points: list[np.ndarray], pad: float) -> tuple[np.ndarray, np.ndarray]:
    allp = np.concatenate([p_ for p_ in points if len(p_)])
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = float(np.max(hi - lo))
    margin = pad + 0.05 * span
    return lo - margin, hi + margin


def animate_robot(
    x: np.ndarray,
    u: np.ndarray | None = None,
    dt: float | None = None,
    params: QuadrotorParams | None = None,
    reference: np.ndarray | None = None,
    fps_max: float = 25.0,
    show_trail: bool = True,
    title: str | None = None,
    *,
    body_scale: float = 1.0,
    figsize: tuple[float, float] | None = None,
    dpi: float = 100,
    t0: float = 0.0,
) -> manimation.FuncAnimation:
    """Animate a quadrotor trajectory in real time.

    Parameters
    ----------
    x : ndarray, shape (T+1, 6) or (6, T+1)
        States, e.g. as returned by the course simulator (``(6, T+1)``).
    u : ndarray, shape (T, 2) or (2, T), optional
        Rotor thrusts, drawn as arrows (control ``k`` at frame ``k``, the last one held).
    dt : float, optional
        Time between states in s; default ``params.dt``.
    params : QuadrotorParams, optional
        Arm length, thrust bound and default ``dt``.
    reference : ndarray, optional
        Reference states ``(N+1, 6)``/``(6, N+1)`` (or positions ``(N+1, 2)``), dashed.
    fps_max : float
        Largest frame rate: every ``ceil(1 / (fps_max * dt))``-th state is shown (the
        last state always), so the frame period is at least ``1 / fps_max`` and playback
        is in real time.
    show_trail : bool
        Draw the path flown so far.
    title : str, optional
        Axes title.
    body_scale : float
        Exaggeration of the drawn body (see :func:`draw_quadrotor`).
    figsize : tuple of float, optional
        Figure size in inches; default about 6 in wide with the data's aspect ratio.
    dpi : float
        Figure resolution (frames of ``to_jshtml`` and the GIF are rendered at it).
    t0 : float
        Time of the first state in s, for the time label.

    Returns
    -------
    FuncAnimation
        Display with :func:`show_animation` in Jupyter, or save with :func:`save_gif` /
        :func:`save_mp4`. Its figure is a pyplot figure (``plt.show()`` plays it in an
        interactive backend); :func:`show_animation` closes it, so call that in the same
        notebook cell to avoid a static copy of the figure below the player.

    Examples
    --------
    >>> anim = animate_robot(x, u, reference=x_ref)  # doctest: +SKIP
    >>> show_animation(anim)  # doctest: +SKIP
    """
    p = check_params(params)
    X = as_time_major(x, NX, "x")
    if len(X) < 1:
        raise ValueError("x must hold at least one state")
    U = _controls(u)
    step_dt = p.dt if dt is None else float(dt)
    if not (np.isfinite(step_dt) and step_dt > 0):
        raise ValueError(f"dt must be a positive number, got {dt!r}")
    if not fps_max > 0:
        raise ValueError(f"fps_max must be positive, got {fps_max!r}")
    stride = max(1, math.ceil(1.0 / (fps_max * step_dt) - 1e-9))
    frames = list(range(0, len(X), stride))
    if frames[-1] != len(X) - 1:
        frames.append(len(X) - 1)

    R = None
    if reference is not None:
        ref = np.asarray(reference, dtype=float)
        R = as_time_major(ref, NX, "reference")[:, [0, 2]] if NX in ref.shape else as_time_major(ref, 2, "reference")
    pos = X[:, [0, 2]]
    u_peak = float(np.nanmax(U, initial=0.0)) / p.u_max if U is not None and U.size and p.u_max > 0 else 0.0
    reach = p.arm * body_scale * 1.3 + _THRUST_ARROW_ARMS * p.arm * min(max(u_peak, 0.0), 1.0)
    lo, hi = _limits([pos] + ([R] if R is not None else []), reach)
    if figsize is None:
        aspect = float(np.clip((hi[1] - lo[1]) / (hi[0] - lo[0]), 0.4, 2.0))
        figsize = (6.0, 5.2 * aspect + (0.9 if title else 0.6))

    with style_context(10.0):
        fig, ax = plt.subplots(figsize=figsize, dpi=dpi, layout="constrained")
        if R is not None:
            ax.plot(R[:, 0], R[:, 1], **_REFERENCE_KW, label="reference", zorder=2)
        (trail,) = ax.plot([], [], color=_TRAIL_COLOR, linewidth=1.6, label="flown path" if show_trail else None,
                           zorder=3)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(state_label(0))
        ax.set_ylabel(state_label(2))
        if title:
            ax.set_title(title)
        if R is not None or show_trail:
            ax.legend(loc="upper right")
        time_text = ax.text(0.02, 0.97, "", transform=ax.transAxes, ha="left", va="top", fontsize=10,
                            bbox={"boxstyle": "round,pad=0.25", "facecolor": "white", "edgecolor": "0.8",
                                  "alpha": 0.9})
        # lay the figure out once on the first frame, then freeze it: running the
        # constrained layout on every frame would double the rendering time
        glyph: list[Artist] = draw_quadrotor(ax, X[0], None if U is None or len(U) == 0 else U[0], p,
                                             body_scale=body_scale)
        freeze_layout(fig)

    def update(k: int) -> list[Artist]:
        for artist in glyph:
            artist.remove()
        glyph.clear()
        if show_trail:
            trail.set_data(pos[: k + 1, 0], pos[: k + 1, 1])
        control = None if U is None or len(U) == 0 else U[min(k, len(U) - 1)]
        glyph.extend(draw_quadrotor(ax, X[k], control, p, body_scale=body_scale))
        time_text.set_text(f"$t$ = {t0 + k * step_dt:5.2f} s")
        return [trail, time_text, *glyph]

    return manimation.FuncAnimation(
        fig, update, frames=frames, interval=1e3 * stride * step_dt, blit=False, repeat=True, cache_frame_data=False
    )


def _figure_of(anim: manimation.Animation) -> Figure | None:
    return getattr(anim, "_fig", None)


def show_animation(
    anim: manimation.Animation, default_mode: str = "loop", embed_limit_mb: float = 50.0
) -> Any:
    """Render ``anim`` as inline JavaScript HTML for Jupyter and close its figure.

    Needs no ffmpeg: frames are embedded as PNG images. The figure is closed afterwards so
    the notebook does not also show a static copy of it.

    Parameters
    ----------
    anim : Animation
    default_mode : {"loop", "once", "reflect"}
        Playback mode of the HTML player.
    embed_limit_mb : float
        Largest size of the embedded frames in MB (matplotlib's default is 20 MB).

    Returns
    -------
    IPython.display.HTML
    """
    from IPython.display import HTML

    try:
        with mpl.rc_context({"animation.embed_limit": float(embed_limit_mb)}):
            html = anim.to_jshtml(default_mode=default_mode)
    finally:
        fig = _figure_of(anim)
        if fig is not None:
            plt.close(fig)
    return HTML(html)


def to_jshtml(anim: manimation.Animation, default_mode: str = "loop", embed_limit_mb: float = 50.0) -> Any:
    """Alias of :func:`show_animation`: an :class:`IPython.display.HTML` player of ``anim``."""
    return show_animation(anim, default_mode=default_mode, embed_limit_mb=embed_limit_mb)


def _fps(anim: manimation.Animation, fps: float | None) -> float:
    if fps is not None:
        return float(fps)
    interval = float(getattr(anim, "_interval", 40.0))
    return 1e3 / interval if interval > 0 else 25.0


def save_gif(anim: manimation.Animation, path: str | Path, fps: float | None = None, dpi: float | None = None) -> Path:
    """Save ``anim`` as an animated GIF with :class:`~matplotlib.animation.PillowWriter`.

    The output is deterministic: the same animation gives a byte-identical file.

    Parameters
    ----------
    anim : Animation
    path : str or Path
        Output file; its directory is created if missing.
    fps : float, optional
        Frame rate; default the animation's own (real time for :func:`animate_robot`).
        GIF frame durations are whole milliseconds (most viewers round to 10 ms).
    dpi : float, optional
        Resolution; default the figure's.

    Returns
    -------
    Path
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    anim.save(out, writer=manimation.PillowWriter(fps=_fps(anim, fps)), dpi=dpi)
    return out


def save_mp4(
    anim: manimation.Animation, path: str | Path, fps: float | None = None, dpi: float | None = None,
    bitrate: int | None = None,
) -> bool:
    """Save ``anim`` as an H.264 MP4 if ffmpeg is available.

    Parameters
    ----------
    anim : Animation
    path : str or Path
        Output file; its directory is created if missing.
    fps : float, optional
        Frame rate; default the animation's own.
    dpi : float, optional
        Resolution; default the figure's.
    bitrate : int, optional
        Bitrate in kbit/s; default ffmpeg's choice.

    Returns
    -------
    bool
        True if the file was written, False (without raising) when
        ``matplotlib.animation.writers.is_available("ffmpeg")`` is false.
    """
    if not manimation.writers.is_available("ffmpeg"):
        return False
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    writer = manimation.FFMpegWriter(fps=_fps(anim, fps), codec="h264", bitrate=bitrate,
                                     extra_args=["-pix_fmt", "yuv420p"])
    anim.save(out, writer=writer, dpi=dpi)
    return True


def _arclength(pos: np.ndarray) -> np.ndarray:
    seg = np.hypot(*np.diff(pos, axis=0).T) if len(pos) > 1 else np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(np.where(np.isfinite(seg), seg, 0.0))])


def _moving_window(pos: np.ndarray, fraction: float = 0.005) -> tuple[int, int]:
    """First and last index of the part of the path between ``fraction`` and ``1 - fraction`` of its length."""
    s = _arclength(pos)
    if s[-1] <= 0:
        return 0, len(pos) - 1
    start = max(int(np.searchsorted(s, fraction * s[-1], side="right")) - 1, 0)
    stop = min(int(np.searchsorted(s, (1.0 - fraction) * s[-1], side="left")), len(pos) - 1)
    return start, max(stop, start)


def _snapshot_indices(pos: np.ndarray, first: int, last: int, n: int, spacing: str) -> np.ndarray:
    if n == 1:
        return np.array([first])
    if last - first + 1 <= n:
        return np.arange(first, last + 1)
    s = _arclength(pos[first : last + 1])
    if spacing == "time" or s[-1] <= 0:
        return np.unique(np.round(np.linspace(first, last, n)).astype(int))
    idx = first + np.searchsorted(s, np.linspace(0.0, s[-1], n), side="left")
    idx[0], idx[-1] = first, last
    return np.unique(np.clip(idx, first, last))


def filmstrip(
    x: np.ndarray,
    u: np.ndarray | None = None,
    params: QuadrotorParams | None = None,
    reference: np.ndarray | None = None,
    n_snapshots: int = 12,
    ax: Axes | None = None,
    title: str | None = None,
    *,
    dt: float | None = None,
    spacing: str = "arclength",
    window: tuple[float, float] | str | None = "auto",
    body_scale: float = 1.0,
    show_thrust: bool = True,
    figsize: tuple[float, float] | None = None,
    colorbar: bool = True,
) -> Figure:
    """Static picture of a trajectory: body snapshots coloured by time along the path.

    Made for print: a new figure is 12 cm wide with 9 pt text. Its layout is computed
    once and frozen (see :func:`~quadrotor_lib.plotting.freeze_layout`) so that saving it
    repeatedly gives identical files.

    Parameters
    ----------
    x : ndarray, shape (T+1, 6) or (6, T+1)
        States.
    u : ndarray, shape (T, 2) or (2, T), optional
        Rotor thrusts, drawn as arrows on the snapshots when ``show_thrust``.
    params : QuadrotorParams, optional
        Arm length, ``u_max`` and default ``dt``.
    reference : ndarray, optional
        Reference states ``(N+1, 6)``/``(6, N+1)`` or positions, dashed.
    n_snapshots : int
        Number of bodies drawn (first and last state of the window included).
    ax : Axes, optional
        Axes to draw on; a new figure otherwise.
    title : str, optional
        Axes title.
    dt : float, optional
        Time step in s; default ``params.dt``.
    spacing : {"arclength", "time"}
        Snapshots equally spaced along the path (default) or in time.
    window : "auto", (t_start, t_stop) or None
        Time span of the snapshots and of the colour scale. ``"auto"`` (default) leaves
        out the still hover at the start and end (the first and last 0.5 % of the path
        length), so the colours resolve the manoeuvre itself; ``None`` uses the whole
        trajectory. The full path line is drawn in any case.
    body_scale : float
        Exaggeration of the drawn body (see :func:`draw_quadrotor`).
    show_thrust : bool
        Draw thrust arrows when ``u`` is given.
    figsize : tuple of float, optional
        Size of a new figure in inches; default 4.72 in (12 cm) wide with a height
        fitted to the path.
    colorbar : bool
        Add a colour bar of the time in s.

    Returns
    -------
    Figure
    """
    if spacing not in ("arclength", "time"):
        raise ValueError(f"spacing must be 'arclength' or 'time', got {spacing!r}")
    if int(n_snapshots) < 1:
        raise ValueError(f"n_snapshots must be >= 1, got {n_snapshots!r}")
    p = check_params(params)
    X = as_time_major(x, NX, "x")
    if len(X) < 1:
        raise ValueError("x must hold at least one state")
    U = _controls(u) if show_thrust else None
    step_dt = p.dt if dt is None else float(dt)
    pos = X[:, [0, 2]]
    R = None
    if reference is not None:
        ref = np.asarray(reference, dtype=float)
        R = as_time_major(ref, NX, "reference")[:, [0, 2]] if NX in ref.shape else as_time_major(ref, 2, "reference")
    if window is None:
        first, last = 0, len(X) - 1
    elif isinstance(window, str):
        if window != "auto":
            raise ValueError(f"window must be 'auto', None or (t_start, t_stop), got {window!r}")
        first, last = _moving_window(pos)
    else:
        t0, t1 = (float(w) for w in window)
        first = int(np.clip(math.ceil(t0 / step_dt - 1e-9), 0, len(X) - 1))
        last = int(np.clip(math.floor(t1 / step_dt + 1e-9), first, len(X) - 1))
    idx = _snapshot_indices(pos, first, last, int(n_snapshots), spacing)
    t_lo, t_hi = first * step_dt, last * step_dt
    norm = Normalize(t_lo, t_hi if t_hi > t_lo else t_lo + step_dt)
    thrust_length = 2.5 * p.arm

    reach = p.arm * body_scale * 1.3 + (thrust_length * 0.5 if U is not None else 0.0)
    lo, hi = _limits([pos] + ([R] if R is not None else []), reach)
    with style_context():
        own = ax is None
        if own:
            if figsize is None:
                aspect = float(np.clip((hi[1] - lo[1]) / (hi[0] - lo[0]), 0.4, 2.0))
                axes_width = 4.72 - (1.35 if colorbar else 0.65)
                figsize = (4.72, axes_width * aspect + (0.85 if title else 0.6))
            fig, ax = plt.subplots(figsize=figsize, layout="constrained")
        else:
            fig = ax.get_figure(root=True)
        if R is not None:
            ax.plot(R[:, 0], R[:, 1], **_REFERENCE_KW, label="reference", zorder=2)
        ax.plot(pos[:, 0], pos[:, 1], color="0.55", linewidth=1.0, label="path", zorder=2.5)
        for rank, k in enumerate(idx):
            color = _TIME_CMAP(norm(k * step_dt))
            control = None if U is None or len(U) == 0 else U[min(k, len(U) - 1)]
            draw_quadrotor(ax, X[k], control, p, color=color, body_scale=body_scale, linewidth=2.5,
                           thrust_length=thrust_length, zorder=4 + rank / len(idx))
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(state_label(0))
        ax.set_ylabel(state_label(2))
        handles, labels = ax.get_legend_handles_labels()
        if U is not None:
            handles.append(FancyArrowPatch((0, 0), (1, 0), arrowstyle="-|>", mutation_scale=9, color=_THRUST_COLOR))
            labels.append(r"thrust $\propto u_i$")
        ax.legend(handles, labels, loc="best", handler_map=_arrow_handler_map())
        if colorbar:
            sm = mpl.cm.ScalarMappable(norm=norm, cmap=_TIME_CMAP)
            cb = fig.colorbar(sm, ax=ax, shrink=0.9, pad=0.02, aspect=25)
            cb.set_label("$t$ [s]")
        if title:
            ax.set_title(title)
        if own:
            freeze_layout(fig)
    return fig


def _arrow_handler_map() -> dict[type, Any]:
    from matplotlib.legend_handler import HandlerPatch

    def make_arrow(legend, orig_handle, xdescent, ydescent, width, height, fontsize):
        return FancyArrowPatch((0, 0.5 * height), (width, 0.5 * height), arrowstyle="-|>", mutation_scale=9,
                               color=orig_handle.get_edgecolor())

    return {FancyArrowPatch: HandlerPatch(patch_func=make_arrow)}
