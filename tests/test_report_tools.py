"""The report checks (tools/check_numbers.py, tools/report.py) and the figure helpers the report embeds."""

import importlib.util
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from quadrotor_lib import viz  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


numbers = _load("check_numbers")
report = _load("report")


def doc(body: str) -> str:
    return "\\documentclass[11pt]{article}\n\\usepackage[margin=2.2cm]{geometry}\n\\begin{document}\n" + body + \
        "\n\\end{document}\n"


def found(body: str) -> list[str]:
    return [token for _, token, _ in numbers.literal_numbers(doc(body))]


@pytest.mark.parametrize("text", [
    r"The cost is 280.90 at the optimum.",
    r"The loop completes in 100\,\% of the runs.",
    r"an error of \qty{0.099}{m}",
    r"a residual of \num{2e-10}",
    r"with $N=250$ knots",
    r"it took .5 s",
])
def test_typed_results_are_flagged(text):
    assert found(text)


@pytest.mark.parametrize("text", [
    r"The cost is \num{\PartOneCost} after \PartOneIterations{} iterations.",
    r"a full $2\pi$ rotation, $k = 0, \dots, N-1$, $x_{k+1} = F(x_k, u_k)$, Part 1 and Part 2.",
    r"\qty{\PartTwoFinalErr}{m} and \qty{\ParamInertia}{kg.m^2} and \si{m/s^2}",
    r"see \cref{fig:p1conv}, \cite{ipopt}, \label{sec:x2} and \input{../figures/part1_ablation.tex}",
    r"\begin{figure}[tbp]\includegraphics[width=0.62\linewidth]{part2_states_controls.pdf}\end{figure}",
    r"\animategraphics[controls,loop,width=0.4\linewidth]{\PartOneAnimFps}{../figures/anim_part1/frame-}{0}{12}",
    r"the smooth step $\fixed{10}\tau^3 - \fixed{15}\tau^4 + 6\tau^5$",
    "% a comment with 3.14 in it\n\\vspace{12pt} text",
    "\\begin{verbatim}\nmake benchmark  # 1000 seeds\n\\end{verbatim}",
])
def test_allowed_contexts_pass(text):
    assert found(text) == []


def test_preamble_is_not_checked_and_line_numbers_point_at_the_line():
    text = doc("line one\nvalue 42 here")
    hits = numbers.literal_numbers(text)
    assert [(token, text.split("\n")[n - 1].strip()) for n, token, _ in hits] == [("42", "value 42 here")]


def test_main_exit_code(tmp_path):
    good, bad = tmp_path / "good.tex", tmp_path / "bad.tex"
    good.write_text(doc(r"cost \num{\PartOneCost}"))
    bad.write_text(doc("cost 280.90"))
    assert numbers.main(["check_numbers", str(good)]) == 0
    assert numbers.main(["check_numbers", str(bad)]) == 1


def test_the_report_has_no_literal_result():
    assert numbers.literal_numbers((ROOT / "report" / "report.tex").read_text()) == []


def test_log_problems_flags_wide_overfull_boxes_and_undefined_references():
    log = "\n".join([
        r"Overfull \hbox (3.2pt too wide) in paragraph at lines 10--12",
        r"Overfull \hbox (12.5pt too wide) in paragraph at lines 20--22",
        r"LaTeX Warning: Reference `fig:x' on page 3 undefined on input line 5.",
        r"Package natbib Warning: Citation `foo' on page 2 undefined on input line 9.",
        r"Warning--I didn't find a database entry for ""bar""",
        "all fine",
    ])
    problems = report.log_problems(log)
    assert len(problems) == 4
    assert not any("3.2pt" in p for p in problems)


def test_report_inputs_include_the_animations_and_no_frame_is_committed():
    assert "figures/*_frames.gif" in report.INPUT_GLOBS
    for name in report.ANIMATIONS:
        assert (report.ROOT / "figures" / f"{name}_frames.gif").exists()
        assert f"{{anim/{name}/frame-}}" in (report.REPORT / "report.tex").read_text()
    assert not list(report.ROOT.glob("figures/anim_*/*.png")), "frames are unpacked at build time, not committed"


# ---------------------------------------------------------------- figures the report embeds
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


def test_save_frames_and_unpack_frames_are_reproducible(tmp_path):
    x = np.zeros((26, 6))
    x[:, 0] = np.linspace(0.0, 1.0, 26)
    anim = viz.animate_robot(x, np.full((25, 2), 2.45), dt=0.04, fps_max=25.0, hover_speedup=1,
                             figsize=(3.0, 2.5))
    gif = tmp_path / "anim_frames.gif"
    n, fps = viz.save_frames(anim, gif, max_frames=5, dpi=40)
    assert n == 5 and fps == pytest.approx(5 / (26 * 0.04))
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
