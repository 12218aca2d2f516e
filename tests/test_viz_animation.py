"""Tests of the quadrotor drawing, the animation frames, GIF files and filmstrips (Agg backend)."""

from __future__ import annotations

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.patches import Ellipse, FancyArrowPatch
from PIL import Image

from quadrotor_lib import viz
from quadrotor_lib.course.model import QuadrotorParams
from quadrotor_lib.viz.filmstrip import snapshot_indices

matplotlib.use("Agg")  # switching to a non-interactive backend works after pyplot is imported
DT = 0.04
# animations built only to inspect their frames are never rendered
pytestmark = pytest.mark.filterwarnings("ignore:Animation was deleted without rendering")


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def hover_loop_hover(hover_s: float = 2.0, move_s: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Still for ``hover_s``, a half circle of radius 0.5 m in ``move_s``, still again: (T+1, 6), (T, 2)."""
    n_h, n_m = round(hover_s / DT), round(move_s / DT)
    phi = np.concatenate([np.zeros(n_h), np.linspace(0.0, np.pi, n_m + 1), np.full(n_h, np.pi)])
    x = np.zeros((len(phi), 6))
    x[:, 0], x[:, 2], x[:, 4] = 0.5 * np.sin(phi), 0.5 * (1 - np.cos(phi)), phi
    x[:, 1], x[:, 3], x[:, 5] = (np.gradient(x[:, i], DT) for i in (0, 2, 4))
    return x, np.full((len(phi) - 1, 2), 2.45)


def test_draw_quadrotor_artists_and_geometry():
    p = QuadrotorParams()
    fig, ax = plt.subplots()
    artists = viz.draw_quadrotor(ax, [1.0, 0, 2.0, 0, np.pi / 2, 0], [p.u_max, 0.0], p)
    body = artists[0]
    # arm along (cos theta, sin theta): vertical at theta = pi/2, length 2 r, centred on the position
    np.testing.assert_allclose(body.get_xdata(), [1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(sorted(body.get_ydata()), [2.0 - p.arm, 2.0 + p.arm])
    assert sum(isinstance(a, Ellipse) for a in artists) == 2
    arrows = [a for a in artists if isinstance(a, FancyArrowPatch)]
    assert [a.get_visible() for a in arrows] == [True, False]  # zero thrust draws no arrow
    with pytest.raises(ValueError, match="control"):
        viz.draw_quadrotor(ax, np.zeros(6), [1.0, 2.0, 3.0])


def test_hover_mask_marks_the_still_phases_less_the_guards():
    x, _ = hover_loop_hover()
    mask = viz.hover_mask(x, DT, guard=0.5, min_hover=1.0)
    t = np.arange(len(x)) * DT
    # still over [0, 2) s and (3, 5] s; 0.5 s cut next to the motion, none at the ends
    assert mask[t < 1.5 - 1e-9].all() and not mask[(t > 1.5 + 1e-9) & (t < 3.5 - 1e-9)].any()
    assert mask[t > 3.5 + DT].all()
    assert not viz.hover_mask(x, DT, min_hover=2.0).any()  # 1.5 s phases are too short for 2 s


def test_animation_frames_real_time_and_fast_forward():
    frames, fast, stride = viz.animation_frames(101, DT, 12.5)
    assert stride == 2 and not fast.any()
    np.testing.assert_array_equal(frames, np.arange(0, 101, 2))
    hover = np.zeros(101, dtype=bool)
    hover[40:] = True
    frames, fast, _ = viz.animation_frames(101, DT, 12.5, hover, hover_speedup=4)
    assert frames[0] == 0 and frames[-1] == 100
    np.testing.assert_array_equal(np.diff(frames[frames <= 40]), 2)
    assert fast.any() and set(np.diff(frames)[fast[:-1]]) == {8}
    with pytest.raises(ValueError, match="hover_speedup"):
        viz.animation_frames(10, DT, 12.5, hover_speedup=0)


def test_gif_frame_count_and_determinism(tmp_path):
    x, u = hover_loop_hover()
    anim = viz.animate_robot(x, u, reference=x, fps_max=12.5, dpi=40)
    frames, _, stride = viz.animation_frames(len(x), DT, 12.5, viz.hover_mask(x, DT), 4)
    real_time = viz.animation_frames(len(x), DT, 12.5)[0]
    assert len(frames) < len(real_time)
    path = viz.save_gif(anim, tmp_path / "a.gif")
    with Image.open(path) as gif:
        assert gif.n_frames == len(frames)
        assert gif.info["duration"] == pytest.approx(1e3 * stride * DT, abs=1)
    again = viz.save_gif(viz.animate_robot(x, u, reference=x, fps_max=12.5, dpi=40), tmp_path / "b.gif")
    assert path.read_bytes() == again.read_bytes()


def test_animation_marks_the_fast_forward(tmp_path):
    x, u = hover_loop_hover()
    anim = viz.animate_robot(x, u, reference=x, fps_max=12.5, dpi=40)
    ax = anim._fig.axes[0]
    frames, fast, _ = viz.animation_frames(len(x), DT, 12.5, viz.hover_mask(x, DT), 4)
    assert list(anim.new_frame_seq()) == frames.tolist()
    anim._func(frames[fast][-1])  # inside the final hover
    texts = [t.get_text() for t in ax.texts]
    assert any("hover, 4× speed" in t for t in texts)
    anim._func(len(x) // 2)  # mid-manoeuvre, real time
    assert not any("hover" in t.get_text() for t in ax.texts)
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("$p_x$ [m]", "$p_y$ [m]")
    plain = viz.animate_robot(x, u, fps_max=12.5, hover_speedup=1, dpi=40)
    assert len(list(plain.new_frame_seq())) == len(viz.animation_frames(len(x), DT, 12.5)[0])


def test_animation_refuses_state_major():
    x, u = hover_loop_hover()
    with pytest.raises(ValueError, match="time-major"):
        viz.animate_robot(x.T, u)


def test_show_animation_closes_its_figure():
    pytest.importorskip("IPython")
    x, u = hover_loop_hover(hover_s=0.2, move_s=0.2)
    anim = viz.animate_robot(x, u, fps_max=12.5, dpi=30)
    html = viz.show_animation(anim)
    assert "<img" in html.data or "animation" in html.data
    assert not plt.fignum_exists(anim._fig.number)


@pytest.mark.parametrize("n", [1, 5, 12])
def test_filmstrip_body_count(n, tmp_path):
    x, u = hover_loop_hover()
    fig = viz.filmstrip(x, u, reference=x, n_snapshots=n, title="film")
    ax, cbar = fig.axes
    bodies = [e for e in ax.patches if isinstance(e, Ellipse)]
    assert len(bodies) == 2 * n  # two propellers per body
    assert (ax.get_xlabel(), ax.get_ylabel(), cbar.get_ylabel()) == ("$p_x$ [m]", "$p_y$ [m]", "$t$ [s]")
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["reference", "path", r"thrust $\propto u_i$"]
    viz.save_figure(fig, "film", tmp_path)
    assert (tmp_path / "film.pdf").stat().st_size > 1000


def test_filmstrip_window_leaves_out_the_hover():
    x, _ = hover_loop_hover()
    idx = snapshot_indices(x[:, [0, 2]], 50, 75, 6)
    assert idx[0] == 50 and idx[-1] == 75 and len(idx) == 6
    fig = viz.filmstrip(x, None, window=(2.0, 3.0), n_snapshots=3, colorbar=False)
    (ax,) = fig.axes
    assert len(ax.get_legend().get_texts()) == 1  # the path only: no thrust without u
    with pytest.raises(ValueError, match="window"):
        viz.filmstrip(x, window="all")


def test_fast_frames_are_the_pixels_of_a_full_redraw():
    """render_frames draws only what a frame changes on a cached background: the same pixels as savefig."""
    import io

    from PIL import Image

    p = QuadrotorParams()
    t = np.linspace(0.0, 2.0, 51)
    x = np.zeros((51, 6))
    x[:, 0], x[:, 2], x[:, 4] = np.cos(t), np.sin(t), 2.0 * t
    u = np.column_stack([4.0 + np.sin(5 * t[:-1]), np.clip(3.0 * np.cos(3 * t[:-1]), 0.0, None)])  # some zero
    anim = viz.animate_robot(x, u, params=p, reference=x, title="check")
    frames = list(anim.new_frame_seq())
    fast = list(viz.render_frames(anim, frames, dpi=72))
    for k, image in zip(frames, fast, strict=True):
        anim._func(k)
        buffer = io.BytesIO()
        anim._fig.savefig(buffer, format="rgba", dpi=72)
        full = Image.frombuffer("RGBA", image.size, buffer.getbuffer(), "raw", "RGBA", 0, 1)
        assert np.array_equal(np.asarray(image), np.asarray(full)), k
    plt.close("all")


def test_any_animation_saves_as_pillow_writes_it(tmp_path):
    """Two axes, or a function that returns nothing: every frame drawn in full, PillowWriter's GIF."""
    import matplotlib.animation as manimation
    from PIL import Image

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(3, 2), dpi=40)
    (l1,) = a1.plot([0, 1], [0, 1])
    (l2,) = a2.plot([0, 1], [0, 1])
    for a in (a1, a2):
        a.set_ylim(0, 3)

    def two(k):
        l1.set_ydata([0, k])
        l2.set_ydata([k, 0])
        return [l1, l2]

    def silent(k):
        l1.set_ydata([0, k])

    for update in (two, silent):
        anim = manimation.FuncAnimation(fig, update, frames=[0, 1, 2, 3], blit=False)
        ours = viz.save_gif(anim, tmp_path / f"{update.__name__}.gif", fps=5)
        anim.save(tmp_path / "pillow.gif", writer=manimation.PillowWriter(fps=5))
        a, b = Image.open(ours), Image.open(tmp_path / "pillow.gif")
        for n in range(4):
            a.seek(n)
            b.seek(n)
            assert np.array_equal(np.asarray(a.convert("RGB")), np.asarray(b.convert("RGB"))), (update.__name__, n)
    plt.close("all")


def test_a_drawn_glyph_is_inside_the_autoscaled_view():
    fig, ax = plt.subplots()
    viz.draw_quadrotor(ax, [5.0, 0, 5.0, 0, 0.3, 0], [3.0, 0.0])
    ax.autoscale_view()
    assert ax.get_xlim()[0] > 4.0 and ax.get_ylim()[0] > 4.0
    plt.close(fig)


def test_save_frames_and_unpack_frames_are_reproducible(tmp_path):
    x = np.zeros((26, 6))
    x[:, 0] = np.linspace(0.0, 1.0, 26)
    anim = viz.animate_robot(x, np.full((25, 2), 2.45), dt=0.04, fps_max=25.0, hover_speedup=1,
                             figsize=(3.0, 2.5))
    gif = tmp_path / "anim_frames.gif"
    n, fps, steps = viz.save_frames(anim, gif, max_frames=5, dpi=40)
    assert n == 5 and fps == pytest.approx(5 / (26 * 0.04))
    assert steps[0] == 0 and steps[-1] == 25 and viz.ReportFrames(n, fps, steps).nearest(13) in (2, 3)
    first = gif.read_bytes()
    assert viz.save_frames(anim, gif, max_frames=5, dpi=40)[0] == 5 and gif.read_bytes() == first
    out = tmp_path / "frames"
    out.mkdir()
    (out / "frame-999.png").write_bytes(b"stale")
    paths = viz.unpack_frames(gif, out)
    assert [p.name for p in paths] == [f"frame-{k:03d}.png" for k in range(5)]
    assert sorted(out.glob("frame-*.png")) == paths  # the stale frame is gone
    pngs = [p.read_bytes() for p in paths]
    assert [p.read_bytes() for p in viz.unpack_frames(gif, out)] == pngs
    assert len(set(pngs)) == 5  # the body moves: every frame differs
    plt.close("all")
    with pytest.raises(ValueError, match="max_frames"):
        viz.save_frames(anim, gif, max_frames=0)
