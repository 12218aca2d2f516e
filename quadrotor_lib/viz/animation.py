r"""Animating a quadrotor trajectory: a player for Jupyter, GIF and MP4 files.

:func:`animate_robot` returns a :class:`~matplotlib.animation.FuncAnimation` playing in
real time (subsampled to at most ``fps_max`` frames per second) except in hover phases,
which play faster and are marked (:mod:`~quadrotor_lib.viz.frames`).
:func:`show_animation` turns it into inline JavaScript HTML for Jupyter (no ffmpeg
needed), :func:`save_gif` and :func:`save_mp4` write files, :func:`save_frames` the report's
subsampled copy as one GIF, which :func:`unpack_frames` turns into the PNG frames LaTeX's
``animate`` package reads, at build time.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import matplotlib as mpl
import matplotlib.animation as manimation
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.artist import Artist
from PIL import Image, ImageSequence

from ..model import NU, NX, QuadrotorParams, check_params
from .arrays import check_time_major, positions
from .body import THRUST_ARROW_ARMS, draw_quadrotor, scene_limits
from .frames import animation_frames, hover_mask
from .style import COLORS, SCENE_REFERENCE_STYLE, freeze_layout, state_label, style_context

__all__ = ["animate_robot", "show_animation", "save_gif", "save_mp4", "save_frames", "unpack_frames"]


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

    pos = X[:, [0, 2]]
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
        label = f"$t$ = {t0 + k * step_dt:5.2f} s"
        time_text.set_text(label + f"\nhover, {int(hover_speedup)}× speed" if fast_at.get(k) else label)
        return [trail, time_text, *glyph]

    return manimation.FuncAnimation(
        fig, update, frames=frames.tolist(), interval=1e3 * stride * step_dt, blit=False, repeat=True,
        cache_frame_data=False,
    )


def show_animation(anim: manimation.Animation, default_mode: str = "loop", embed_limit_mb: float = 50.0) -> Any:
    """Render ``anim`` as inline JavaScript HTML for Jupyter and close its figure.

    Needs no ffmpeg: frames are embedded as PNG images, so the output is large (about
    10 kB per frame at 100 dpi); a notebook meant for review shows a saved GIF instead.
    The figure is closed afterwards so the notebook does not also show a static copy.

    Parameters
    ----------
    anim : Animation
        Animation to render.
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
        plt.close(anim._fig)
    return HTML(html)


def _fps(anim: manimation.Animation, fps: float | None) -> float:
    if fps is not None:
        return float(fps)
    interval = float(getattr(anim, "_interval", 40.0))
    return 1e3 / interval if interval > 0 else 25.0


def _writer_target(path: str | Path) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    return out


def save_gif(anim: manimation.Animation, path: str | Path, fps: float | None = None, dpi: float | None = None) -> Path:
    """Save ``anim`` as an animated GIF with :class:`~matplotlib.animation.PillowWriter`.

    The output is deterministic: the same animation gives a byte-identical file.

    Parameters
    ----------
    anim : Animation
        Animation to save.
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
    out = _writer_target(path)
    anim.save(out, writer=manimation.PillowWriter(fps=_fps(anim, fps)), dpi=dpi)
    return out


def save_mp4(
    anim: manimation.Animation, path: str | Path, fps: float | None = None, dpi: float | None = None,
    bitrate: int | None = None,
) -> bool:
    """Save ``anim`` as an H.264 MP4 if ffmpeg is available.

    Parameters
    ----------
    anim, path, fps, dpi
        As in :func:`save_gif`.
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
    writer = manimation.FFMpegWriter(fps=_fps(anim, fps), codec="h264", bitrate=bitrate,
                                     extra_args=["-pix_fmt", "yuv420p"])
    anim.save(_writer_target(path), writer=writer, dpi=dpi)
    return True


def save_frames(
    anim: manimation.FuncAnimation, path: str | Path, max_frames: int = 60, dpi: float = 60,
) -> tuple[int, float]:
    """Save at most ``max_frames`` evenly spaced frames of ``anim`` as one GIF, the report's copy.

    The report's ``\\animategraphics`` needs the frames as separate images; they are not
    committed but unpacked from this file at build time (:func:`unpack_frames`), so the
    repository holds one file per animation instead of a folder of PNGs. The file is
    byte-reproducible. Returned with it: the number of frames and the frame rate that keeps
    the animation's own playback speed, for
    ``\\animategraphics[...]{fps}{directory/frame-}{000}{n-1}``.

    Parameters
    ----------
    anim : FuncAnimation
        An animation from :func:`animate_robot`.
    path : str or Path
        Output GIF; its directory is created if missing.
    max_frames : int
        Largest number of frames written.
    dpi : float
        Resolution of the frames.

    Returns
    -------
    frames : int
    fps : float
        Frames per second of the subsampled sequence at the original playback speed.
    """
    if max_frames < 1:
        raise ValueError(f"max_frames must be at least 1, got {max_frames!r}")
    frames = list(anim.new_frame_seq())
    pick = np.unique(np.linspace(0, len(frames) - 1, min(max_frames, len(frames))).round().astype(int))
    fig = anim._fig
    anim._draw_was_started = True  # rendered here: no "deleted without rendering" warning
    images = []
    for idx in pick:
        anim._func(frames[idx], *anim._args)
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=dpi, metadata={"Software": None})
        images.append(Image.open(buffer).convert("RGB").quantize(256, method=Image.Quantize.MEDIANCUT, dither=0))
    duration = len(frames) * float(getattr(anim, "_interval", 40.0)) / 1e3
    fps = len(pick) / duration if duration > 0 else 10.0
    out = _writer_target(path)
    images[0].save(out, save_all=True, append_images=images[1:], duration=round(1e3 / fps), loop=0)
    return len(pick), fps


def unpack_frames(path: str | Path, directory: str | Path, prefix: str = "frame-") -> list[Path]:
    """Write the frames of the GIF at ``path`` as ``directory/<prefix>000.png``, ``001``, ...

    Older ``<prefix>*.png`` files there are removed first; the PNGs are byte-reproducible.
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob(f"{prefix}*.png"):
        old.unlink()
    paths = []
    with Image.open(path) as gif:
        for n, frame in enumerate(ImageSequence.Iterator(gif)):
            paths.append(out / f"{prefix}{n:03d}.png")
            frame.convert("RGB").save(paths[-1], format="png")
    return paths
