"""Tests of the static figures of quadrotor_lib.viz on a short trajectory (Agg backend).

Each entry point draws, saves its files, and the test checks what a reader relies on:
the number of axes, labels with units, legend entries, and byte-identical re-saves.
"""

from __future__ import annotations

import io

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest
from PIL import Image

from quadrotor_lib import viz

matplotlib.use("Agg")  # switching to a non-interactive backend works after pyplot is imported
T = 40
DT = 0.04


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture
def trajectory():
    """A quarter turn on a circle of radius 0.5 m in T steps, time-major: (T+1, 6), (T, 2)."""
    k = np.arange(T + 1)
    phi = 0.5 * np.pi * k / T
    x = np.zeros((T + 1, 6))
    x[:, 0], x[:, 2], x[:, 4] = 0.5 * np.sin(phi), 0.5 * (1 - np.cos(phi)), phi
    x[:, 1], x[:, 3] = np.gradient(x[:, 0], DT), np.gradient(x[:, 2], DT)
    x[:, 5] = np.gradient(phi, DT)
    u = np.column_stack([np.linspace(2.0, 4.0, T), np.linspace(3.0, 1.0, T)])
    return x, u


def _labels(fig):
    return [ax.get_ylabel() for ax in fig.axes]


def test_states_controls_panels_and_units(trajectory, tmp_path):
    x, u = trajectory
    t = np.arange(T + 1) * DT
    fig = viz.plot_states_controls(t, x, u, reference=x, u_ref=u, push_times=[0.4, 1.2], title="test")
    assert len(fig.axes) == 8
    assert _labels(fig) == ["$p_x$ [m]", "$v_x$ [m/s]", "$p_y$ [m]", "$v_y$ [m/s]", "$\\theta$ [rad]",
                            "$\\omega$ [rad/s]", "$u_1$ [N]", "$u_2$ [N]"]
    assert [ax.get_xlabel() for ax in fig.axes[-2:]] == ["$t$ [s]", "$t$ [s]"]
    legend = [text.get_text() for text in fig.legends[0].get_texts()]
    assert legend == ["trajectory", "reference", "thrust bounds", "push instant"]
    # thrusts are steps held over each interval: the last value is held to t[-1]
    line = fig.axes[6].get_lines()[0]
    assert line.get_drawstyle() == "steps-post"
    np.testing.assert_allclose(line.get_xdata()[[0, -1]], [0.0, T * DT])
    paths = viz.save_figure(fig, "states", tmp_path)
    assert [p.name for p in paths] == ["states.pdf", "states.png"]
    assert all(p.stat().st_size > 1000 for p in paths)


def test_states_controls_refuses_state_major(trajectory):
    x, u = trajectory
    with pytest.raises(ValueError, match=r"time-major.*x\.T"):
        viz.plot_states_controls(None, x.T, u)
    with pytest.raises(ValueError, match="u must be time-major"):
        viz.plot_states_controls(None, x, u.T)


def test_save_figure_is_byte_reproducible(trajectory, tmp_path):
    x, _ = trajectory
    first = viz.save_figure(viz.plot_path({"a": x}), "p", tmp_path / "one")
    second = viz.save_figure(viz.plot_path({"a": x}), "p", tmp_path / "two")
    for a, b in zip(first, second, strict=True):
        assert a.read_bytes() == b.read_bytes()
    assert b"CreationDate" not in first[0].read_bytes()
    assert b"matplotlib" not in first[1].read_bytes().lower()  # no PNG Software stamp


def test_path_axes_and_altitude_band(trajectory, tmp_path):
    x, _ = trajectory
    fig = viz.plot_path({"flown": x, "positions": x[:, [0, 2]] + 0.1}, reference=x, min_altitude=0.0, title="t")
    (ax,) = fig.axes
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("$p_x$ [m]", "$p_y$ [m]")
    assert ax.get_aspect() == 1.0
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["reference", "flown", "positions", "$p_y < 0$ m (forbidden)"]
    assert ax.get_ylim()[0] < 0.0  # the forbidden region is in view
    viz.save_figure(fig, "path", tmp_path, formats=("png",))
    assert (tmp_path / "path.png").exists()


def test_path_refuses_other_widths():
    with pytest.raises(ValueError, match="states"):
        viz.plot_path({"bad": np.zeros((10, 3))})


def test_convergence_shows_residual_and_its_three_components(tmp_path, plan):
    result = plan
    fig = viz.plot_convergence(result)
    assert len(fig.axes) == 3
    ax_kkt, ax_cost, ax_step = fig.axes
    assert ax_kkt.get_yscale() == "log"
    labels = [t.get_text() for t in ax_kkt.get_legend().get_texts()]
    assert labels == ["floor $10^{-9}$ (values below on it)", "KKT residual", "primal infeasibility",
                      "stationarity", "complementarity"]
    floor, kkt, primal, stat, comp = (line.get_ydata() for line in ax_kkt.get_lines())
    np.testing.assert_array_equal(floor, [1e-9, 1e-9])
    # one more point than the history: the final iterate of a converged solve
    assert len(kkt) == len(result.history) + 1
    np.testing.assert_allclose(kkt, np.maximum.reduce([primal, stat, comp]))
    # below the floor only rounding is left: drawn on the floor, not at its CPU-dependent value
    assert result.primal_infeasibility < 1e-9 and primal[-1] == 1e-9 and min(kkt.min(), stat.min()) >= 1e-9
    # the residual is a wide band under the components, so neither hides the other
    band, *components = ax_kkt.get_lines()[1:]
    assert band.get_linewidth() > 2 * max(c.get_linewidth() for c in components)
    assert band.get_zorder() < min(c.get_zorder() for c in components)
    assert (ax_cost.get_ylabel(), ax_step.get_xlabel()) == ("cost", "SQP iteration")
    assert "converged" in fig._suptitle.get_text()
    viz.save_figure(fig, "conv", tmp_path)
    with pytest.raises(ValueError, match="floor"):
        viz.plot_convergence(result, floor=0.0)


@pytest.mark.parametrize("kind", ["series", "hist"])
def test_solve_times(kind, tmp_path):
    rng = np.random.default_rng(0)
    times = {"RTI": 1e-3 * (3 + rng.random(50)), "SQP": 1e-3 * (10 + rng.random(50))}
    fig = viz.plot_solve_times(times, kind=kind, title="times")
    (ax,) = fig.axes
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels[0].startswith("RTI (median") and labels[-1] == "control period 40 ms"
    assert "solve time [ms]" in (ax.get_ylabel(), ax.get_xlabel())
    viz.save_figure(fig, f"times_{kind}", tmp_path)


def test_solve_times_refuses_unknown_kind():
    with pytest.raises(ValueError, match="kind"):
        viz.plot_solve_times({"a": [0.001]}, kind="pie")


def test_style_font_sizes_stay_readable():
    assert min(viz.STYLE[k] for k in ("font.size", "axes.labelsize", "legend.fontsize", "xtick.labelsize")) >= 7
    with viz.style_context(8.0):
        assert matplotlib.rcParams["axes.titlesize"] == 9.0


def test_figure_png_is_a_small_deterministic_palette_png(trajectory, tmp_path):
    x, u = trajectory
    fig = viz.plot_states_controls(None, x, u)
    png = viz.figure_png(fig)
    assert png == viz.figure_png(fig)
    (path,) = viz.save_figure(fig, "full", tmp_path, formats=("png",), dpi=100)
    assert len(png) < 0.7 * path.stat().st_size
    with Image.open(io.BytesIO(png)) as image:
        assert image.mode == "P"
    with pytest.raises(ValueError, match="colors"):
        viz.figure_png(fig, colors=1)


def test_show_figure_displays_once_and_closes(trajectory, monkeypatch):
    pytest.importorskip("IPython")
    import IPython.display

    shown = []
    monkeypatch.setattr(IPython.display, "display", shown.append)
    fig = viz.plot_path({"a": trajectory[0]})
    assert viz.show_figure(fig) is None
    assert len(shown) == 1 and shown[0].format == "png"
    assert not plt.fignum_exists(fig.number)


def test_push_arrows_on_the_velocity_panels():
    t = np.arange(6) * 0.04
    x = np.zeros((6, 6))
    u = np.full((5, 2), 2.45)
    w = np.zeros((5, 3))
    w[1] = (0.5, -0.2, 0.0)
    fig = viz.plot_states_controls(t, x, u, pushes=w)
    arrows = {i: [a for a in ax.texts if a.arrow_patch is not None] for i, ax in enumerate(fig.axes[:6])}
    assert [len(arrows[i]) for i in range(6)] == [0, 1, 0, 1, 0, 0]  # v_x and v_y pushed, omega not
    (a,) = arrows[1]
    assert a.xy == pytest.approx((t[2], 0.0)) and a.xyann == pytest.approx((t[2], -0.5))
    assert any("push" in text.get_text() for text in fig.legends[0].get_texts())
    plt.close(fig)
    with pytest.raises(ValueError):
        viz.plot_states_controls(t, x, u, pushes=np.zeros((5, 2)))


def test_figures_dir_follows_the_environment(tmp_path, monkeypatch):
    monkeypatch.delenv(viz.save.FIGURES_ENV, raising=False)
    assert viz.figures_dir(tmp_path / "default") == tmp_path / "default" and (tmp_path / "default").is_dir()
    monkeypatch.setenv(viz.save.FIGURES_ENV, str(tmp_path / "redirected"))  # what `make test` sets
    assert viz.figures_dir(tmp_path / "default") == tmp_path / "redirected" and (tmp_path / "redirected").is_dir()
