"""The report checks: tools/check_numbers.py (no result typed by hand) and tools/report.py (build, inputs, log)."""

import importlib.util
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import pytest  # noqa: E402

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


def test_figure_fonts_checks_the_subscript_of_a_label_not_only_the_label(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    fonts = _load("figure_fonts")
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.set_xlabel("$p_x$ [m]", fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    fig.savefig(tmp_path / "label.pdf")
    plt.close(fig)
    width, sizes = fonts.text_sizes(tmp_path / "label.pdf")
    text, script = max(t for t, _ in sizes), min(s for _, s in sizes)
    assert text == pytest.approx(9.0) and 5.5 < script < 7.0  # matplotlib's subscripts are 0.7 of the text
    monkeypatch.setattr(fonts, "_GRAPHICS", (tmp_path,))
    sizes_file = tmp_path / "report.figsizes"
    sizes_file.write_text(f"label.pdf {width}pt\n")  # printed at its own size: 9 pt text, 6.3 pt subscript
    assert fonts.check(sizes_file) == []
    sizes_file.write_text(f"label.pdf {0.85 * width}pt\n")  # the text still passes, the subscript does not
    problems = fonts.check(sizes_file)
    assert len(problems) == 1 and "script glyph" in problems[0]
