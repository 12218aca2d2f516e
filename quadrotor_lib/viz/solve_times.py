r"""Per-step solve times of controllers against the control period."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..course.model import QuadrotorParams, check_params
from .style import COLORS, LINESTYLES, LOG_FLOOR, freeze_layout, new_axes, style_context

__all__ = ["plot_solve_times"]


def plot_solve_times(
    times_s: Mapping[str, np.ndarray],
    period: float | None = None,
    ax: Axes | None = None,
    *,
    params: QuadrotorParams | None = None,
    kind: str = "series",
    title: str | None = None,
    figsize: tuple[float, float] = (6.3, 3.4),
) -> Figure:
    """Per-step solve times of one or more controllers against the control period.

    Parameters
    ----------
    times_s : mapping of str to ndarray
        Labelled solve times in seconds, one per control step.
    period : float, optional
        Control period in s (default ``params.dt``, 40 ms), a horizontal line labelled
        ``"control period 40 ms"``.
    ax : Axes, optional
        Axes to draw on; a new figure otherwise.
    params : QuadrotorParams, optional
        Source of the default period.
    kind : {"series", "hist"}
        ``"series"``: time in ms (log scale) against the time of the step (s); ``"hist"``: histogram of
        the times on logarithmic bins, the period a vertical line.
    title : str, optional
        Axes title.
    figsize : tuple of float
        Size of a new figure in inches.

    Returns
    -------
    Figure
        Legend entries carry the median and maximum of each series.

    Raises
    ------
    ValueError
        If ``kind`` is neither ``"series"`` nor ``"hist"``.
    """
    if kind not in ("series", "hist"):
        raise ValueError(f"kind must be 'series' or 'hist', got {kind!r}")
    if period is None:
        period = check_params(params).dt
    period_ms = 1e3 * float(period)
    data = {name: 1e3 * np.asarray(v, dtype=float).ravel() for name, v in times_s.items()}
    with style_context():
        own = ax is None
        fig, ax = new_axes(ax, figsize)
        finite = [v[np.isfinite(v) & (v > 0)] for v in data.values()]
        finite = [v for v in finite if v.size]
        vmin = min([v.min() for v in finite] + [period_ms])
        vmax = max([v.max() for v in finite] + [period_ms])
        for k, (name, v) in enumerate(data.items()):
            ok = v[np.isfinite(v)]
            stats = f" (median {np.median(ok):.3g} ms, max {ok.max():.3g} ms)" if ok.size else ""
            color = COLORS[k % len(COLORS)]
            if kind == "series":
                ax.plot(period * np.arange(len(v)), np.clip(v, LOG_FLOOR, None), color=color,
                        linestyle=LINESTYLES[k % len(LINESTYLES)], linewidth=1.0, label=name + stats)
            else:
                bins = np.geomspace(vmin / 1.2, vmax * 1.2, 40)
                ax.hist(np.clip(ok, LOG_FLOOR, None), bins=bins, histtype="step", color=color, linewidth=1.3,
                        label=name + stats)
        line_kw = {"color": "0.2", "linestyle": "--", "linewidth": 1.2, "label": f"control period {period_ms:g} ms"}
        if kind == "series":
            ax.axhline(period_ms, **line_kw)
            ax.set_yscale("log")
            ax.set_xlabel("time [s]")
            ax.set_ylabel("solve time [ms]")
            # head room above the data for the legend (about one text line per entry)
            bottom = vmin / 1.5
            frac = min(0.6, 0.04 + 0.085 * (len(data) + 1) * 3.4 / fig.get_figheight())
            span = np.log10(vmax * 1.2 / bottom)
            ax.set_ylim(bottom, vmax * 1.2 * 10 ** (frac * span / (1.0 - frac)))
        else:
            ax.axvline(period_ms, **line_kw)
            ax.set_xscale("log")
            ax.set_xlabel("solve time [ms]")
            ax.set_ylabel("control steps")
        ax.legend(loc="upper left" if kind == "series" else "best")
        if title:
            ax.set_title(title)
        if own:
            freeze_layout(fig)
    return fig
