r"""Playing and saving animations: Jupyter's player, GIF and MP4 files, the report's frames.

:func:`show_animation` turns an animation into inline JavaScript HTML for Jupyter (no ffmpeg
needed), :func:`save_gif` and :func:`save_mp4` write files, :func:`save_frames` the report's
subsampled copy as one GIF, which :func:`unpack_frames` turns into the PNG frames LaTeX's
``animate`` package reads, at build time. The GIFs are rendered by :func:`render_frames`: the
figure is drawn once without the artists a frame changes (and those above them), and each frame
draws only those on that background -- the same pixels as a full redraw, with far less drawing per frame.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any, NamedTuple

import matplotlib as mpl
import matplotlib.animation as manimation
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from PIL import Image, ImageSequence

__all__ = ["ReportFrames", "render_frames", "save_animations", "save_frames", "save_gif", "save_mp4", "show_animation",
           "unpack_frames"]


def render_frames(anim: manimation.FuncAnimation, frames: list | None = None, dpi: float | None = None
                  ) -> Iterator[Image.Image]:
    """The RGBA images of ``frames`` (default: all) of a :class:`~matplotlib.animation.FuncAnimation`, at ``dpi``
    (default the figure's): the pixels :meth:`~matplotlib.figure.Figure.savefig` gives for each frame.

    When the animation's function returns the artists it changes, all in one axes (as
    :func:`~quadrotor_lib.viz.animation.animate_robot`'s does), the figure is drawn once without them and
    every artist of that axes drawn after them (zorder at least theirs), and each frame restores that
    background and draws those artists in the order a full draw would (figure-level artists must not
    overlap them); otherwise every frame is a full ``savefig``.
    """
    fig = anim._fig
    frames = list(anim.new_frame_seq()) if frames is None else frames
    anim._draw_was_started = True  # rendered here: no "deleted without rendering" warning
    changed = anim._func(frames[0], *anim._args)
    axes = {a.axes for a in changed} if isinstance(changed, list | tuple) and changed else set()
    if len(axes) != 1 or None in axes:
        yield from _full_frames(anim, frames, dpi)
        return
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    old_dpi, ax = fig.dpi, axes.pop()
    zmin = min(a.get_zorder() for a in changed)
    above = [a for a in ax.get_children() if a is not ax.patch and a.get_zorder() >= zmin]
    flags = [a.get_animated() for a in above]
    try:
        if dpi is not None:
            fig.dpi = dpi
        for a in above:
            a.set_animated(True)
        canvas.draw()
        background = canvas.copy_from_bbox(fig.bbox)
        for frame in frames:
            anim._func(frame, *anim._args)
            canvas.restore_region(background)
            renderer = canvas.get_renderer()
            for a in sorted((a for a in ax.get_children() if a.get_animated()), key=lambda a: a.get_zorder()):
                a.draw(renderer)
            yield Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(), "raw", "RGBA", 0, 1).copy()
    finally:
        for a, flag in zip(above, flags, strict=True):
            a.set_animated(flag)
        fig.dpi = old_dpi


def _full_frames(anim: manimation.FuncAnimation, frames: list, dpi: float | None) -> Iterator[Image.Image]:
    """Each frame drawn in full (any animation function)."""
    fig = anim._fig
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    old_dpi = fig.dpi
    try:
        if dpi is not None:
            fig.dpi = dpi
        for frame in frames:
            anim._func(frame, *anim._args)
            canvas.draw()
            yield Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(), "raw", "RGBA", 0, 1).copy()
    finally:
        fig.dpi = old_dpi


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
    """Save ``anim`` as an animated GIF, its frames by :func:`render_frames`, written as
    :class:`~matplotlib.animation.PillowWriter` writes them.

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
    if not isinstance(anim, manimation.FuncAnimation):
        anim.save(out, writer=manimation.PillowWriter(fps=_fps(anim, fps)), dpi=dpi)
        return out
    images = [im if im.getextrema()[3][0] < 255 else im.convert("RGB") for im in render_frames(anim, dpi=dpi)]
    images[0].save(out, save_all=True, append_images=images[1:], duration=int(1000 / _fps(anim, fps)), loop=0)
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


class ReportFrames(NamedTuple):
    """The report's copy of an animation: its number of frames, their rate, and the state index each shows."""

    count: int
    fps: float
    steps: tuple[int, ...]

    def nearest(self, step: int) -> int:
        """The frame showing the state nearest to index ``step`` (e.g. the poster frame of the report)."""
        return int(np.argmin(np.abs(np.asarray(self.steps) - step)))

    def macros(self, prefix: str, poster_step: int) -> dict[str, str]:
        """The report's macros for ``\\animategraphics``: ``<prefix>AnimFrames``, ``AnimLast`` (as the frame files
        spell it), ``AnimFps`` and ``AnimPoster`` (the frame nearest the state ``poster_step``)."""
        return {f"{prefix}AnimFrames": str(self.count), f"{prefix}AnimLast": f"{self.count - 1:03d}",
                f"{prefix}AnimFps": f"{self.fps:.2f}", f"{prefix}AnimPoster": str(self.nearest(poster_step))}


def save_frames(
    anim: manimation.FuncAnimation, path: str | Path, max_frames: int = 60, dpi: float = 60,
) -> ReportFrames:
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
    ReportFrames
        The number of frames, the frames per second of the subsampled sequence at the original
        playback speed, and the state index of each frame.
    """
    if max_frames < 1:
        raise ValueError(f"max_frames must be at least 1, got {max_frames!r}")
    frames = list(anim.new_frame_seq())
    pick = np.unique(np.linspace(0, len(frames) - 1, min(max_frames, len(frames))).round().astype(int))
    images = [im.convert("RGB").quantize(256, method=Image.Quantize.MEDIANCUT, dither=0)
              for im in render_frames(anim, [frames[i] for i in pick], dpi=dpi)]
    duration = len(frames) * float(getattr(anim, "_interval", 40.0)) / 1e3
    fps = len(pick) / duration if duration > 0 else 10.0
    out = _writer_target(path)
    images[0].save(out, save_all=True, append_images=images[1:], duration=round(1e3 / fps), loop=0)
    return ReportFrames(len(pick), fps, tuple(int(frames[i]) for i in pick))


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


def save_animations(x: np.ndarray, u: np.ndarray | None, gif: str | Path, frames: str | Path, *, title: str,
                    max_frames: int = 60, report_figsize: tuple[float, float] = (3.8, 3.6), report_dpi: float = 90,
                    **options) -> ReportFrames:
    """The two animations a notebook writes: the titled GIF at ``gif`` (:func:`save_gif`), and the report's
    smaller untitled copy, sized so its text prints at 7 pt or more, as at most ``max_frames`` frames at
    ``frames`` (:func:`save_frames`, unpacked when the report is built). ``options`` go to
    :func:`~quadrotor_lib.viz.animation.animate_robot` for both. Returns the report copy's :class:`ReportFrames`."""
    from .animation import animate_robot

    save_gif(animate_robot(x, u, title=title, **options), gif)
    small = animate_robot(x, u, figsize=report_figsize, **options)
    saved = save_frames(small, frames, max_frames=max_frames, dpi=report_dpi)
    plt.close("all")
    return saved

