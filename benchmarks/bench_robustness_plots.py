"""The figures of ``bench_robustness.py``: excursions against push scale, the Bonus's lowest altitudes, the sweep."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quadrotor_lib.course.disturbance import PushModel
from quadrotor_lib.course.tightening import altitude_backoff


def push_only_bound(scale: float) -> float:
    """Least altitude a single push of scale ``scale`` costs the plan's state: the Bonus back-off
    sum with the push bound :math:`s\\bar w` and full upward thrust :math:`2u_{\\max}/m - g`, at hover."""
    return float(altitude_backoff(PushModel.course().scaled(scale), steps=250)[-1])


def _finish(fig, axes, stem: Path) -> None:
    """8 pt ticks and labels on ``axes``; ``stem``.pdf and ``stem``.png (byte-reproducible); the figure closed."""
    import matplotlib.pyplot as plt

    for ax in axes:
        ax.tick_params(labelsize=8)
        ax.xaxis.label.set_size(8)
        ax.yaxis.label.set_size(8)
    fig.savefig(stem.with_suffix(".pdf"), metadata={"CreationDate": None})
    fig.savefig(stem.with_suffix(".png"), dpi=150, metadata={"Software": None})
    plt.close(fig)


def plot_excursions(out: Path, runs: list[dict], lowest: float) -> None:
    """Deepest point of every run against push scale, with the single-push bound; drop after the
    last push against the least possible drop from the same state."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [r for r in runs if int(float(r["horizon"])) == 50]
    scales = sorted({float(r["push_scale"]) for r in runs})
    rng = np.random.default_rng(0)  # horizontal jitter of the strip plot only
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(6.3, 2.6), constrained_layout=True)
    for i, a in enumerate(scales):
        group = [r for r in runs if float(r["push_scale"]) == a]
        ax1.scatter(a + 0.06 * rng.standard_normal(len(group)), [float(r["deepest_below_start"]) for r in group],
                    s=4, color=f"C{i}", alpha=0.5)
        pushed = [r for r in group if np.isfinite(float(r["drop_after_push"]))]
        ax2.scatter([float(r["least_drop_after_push"]) for r in pushed], [float(r["drop_after_push"]) for r in pushed],
                    s=6, color=f"C{i}", alpha=0.6, label=f"$s = {a:g}$")
    fine = np.linspace(min(scales), max(scales), 50)
    ax1.plot(fine, [lowest - push_only_bound(a) for a in fine], "k-", linewidth=1.0,
             label="plan's lowest point $-$ single-push bound")
    ax1.set_yscale("symlog", linthresh=0.5)  # linear above -0.5 m, logarithmic below
    ticks = [0.0, -0.25, -0.5, -1.0, -2.0, -4.0, -8.0]
    ax1.set_yticks(ticks, [f"{t:g}".replace("-", "\u2212") for t in ticks])
    ax1.set(xlabel="push scale $s$", ylabel="lowest altitude [m]")
    ax1.legend(fontsize=7, loc="lower left")
    top = max(float(r["least_drop_after_push"]) for r in runs if np.isfinite(float(r["least_drop_after_push"])))
    ax2.plot([0, top], [0, top], "k-", linewidth=0.8, label="drop = least possible drop")
    ax2.set(xlabel="least possible drop after the last push [m]", ylabel="drop to the lowest point [m]")
    ax2.legend(fontsize=7, loc="upper right")
    _finish(fig, (ax1, ax2), out / "robustness_excursions")


def plot_bonus_altitude(out: Path, robust: list[dict], nominal: list[dict]) -> None:
    """Histogram of the lowest altitude after the pushes of every Bonus run, robust bound against the nominal one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lows = 1e3 * np.array([r["lowest_after_push"] for r in robust])
    nominal_lows = 1e3 * np.array([r["lowest_after_push"] for r in nominal])
    fig, ax = plt.subplots(figsize=(6.3, 2.1), constrained_layout=True)
    edges = np.linspace(min(lows.min(), nominal_lows.min(initial=0.0)) - 1.0, max(lows.max(), 1.0) + 1.0, 41)
    ax.hist(nominal_lows, bins=edges, color="C3", alpha=0.6, label=f"nominal bound ({len(nominal_lows)} runs)")
    ax.hist(lows, bins=edges, color="C0", alpha=0.8, label=f"robust bound ({len(lows)} runs)")
    ax.axvline(0.0, color="k", linewidth=0.8, label="$p_y = 0$")
    ax.set_yscale("log")  # the two studies have different sizes
    ax.yaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))  # 1, 10, 100: no exponents
    ax.set(xlabel="lowest altitude in the steps after the pushes [mm]", ylabel="runs (log scale)")
    ax.legend(fontsize=9, loc="upper left")
    _finish(fig, (ax,), out / "robustness_bonus_altitude")


def plot_sweep(out: Path, sweep_rows) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scale_rows = sorted((r for r in sweep_rows if r["horizon"] == 50), key=lambda r: r["push_scale"])
    horizon_rows = sorted((r for r in sweep_rows if r["push_scale"] == 1.0), key=lambda r: r["horizon"])
    fig, axes = plt.subplots(1, 3, figsize=(6.3, 2.5), constrained_layout=True)
    s = [r["push_scale"] for r in scale_rows]
    axes[0].plot(s, [r["completed_pct"] for r in scale_rows], "o-", label="loop completed")
    axes[0].plot(s, [r["settled_pct"] for r in scale_rows], "s--", label="settled at 10 s")
    axes[0].set(xlabel="push scale $s$", ylabel="runs [%]", ylim=(0, 105))
    axes[0].legend(fontsize=8, loc="lower left")
    axes[1].plot(s, [r["deepest_below_start_m"] for r in scale_rows], "o-")
    axes[1].set(xlabel="push scale $s$", ylabel="lowest altitude [m]")
    n = [r["horizon"] for r in horizon_rows]
    rms_mm = [1e3 * r["mean_rms_tracking_m"] for r in horizon_rows]
    axes[2].plot(n, rms_mm, "o-", label="mean RMS error [mm]")
    axes[2].set_ylim(0.0, 1.3 * max(rms_mm))  # from zero: the differences between horizons are sub-millimetre
    ax2 = axes[2].twinx()
    ax2.plot(n, [r["median_solve_ms"] for r in horizon_rows], "s--", color="C1", label="median step [ms]")
    axes[2].set(xlabel="horizon $N$", ylabel="mean RMS tracking error [mm]")
    ax2.set_ylabel("median step [ms]")
    handles = axes[2].get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
    axes[2].legend(handles, [h.get_label() for h in handles], fontsize=7.5, loc="lower center",
                   bbox_to_anchor=(0.5, 1.0), frameon=False)
    _finish(fig, (*axes, ax2), out / "robustness_sweep")

