"""Build the LaTeX report and check that the committed PDF is up to date.

``python tools/report.py build``  unpacks the animations' frames from the committed GIFs
(report/anim/, not committed), compiles report/report.tex with latexmk (pdfLaTeX) in a
build folder, copies the PDF to report/report.pdf and records the SHA-256 of every input
(report sources, figures, generated tables and macros) in report/report.inputs.sha256.

``python tools/report.py check``  recomputes those hashes and fails when the committed PDF
is stale, then compiles a clean copy in a temporary folder and fails on LaTeX errors,
undefined references or citations and missing files.

Builds are byte-reproducible: the preamble of report.tex omits the dates and the document
ID, and every compilation runs with ``SOURCE_DATE_EPOCH`` (and ``FORCE_SOURCE_DATE=1``) set to
the date of the newest benchmark run among the inputs (:func:`inputs_date`), so the same sources
always give the same report.pdf, dated by the measurements it reports.

``check`` also checks the layout: the main text (up to the appendix) at most ``MAIN_PAGES``
pages, the appendix at most ``APPENDIX_PAGES``, and every figure's text at least 7 pt at its
printed size (:mod:`figure_fonts`).
"""

from __future__ import annotations

import datetime
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REPORT = ROOT / "report"
HASH_FILE = REPORT / "report.inputs.sha256"
INPUT_GLOBS = [
    "report/*.tex",
    "report/*.bib",
    "figures/*.pdf",
    "figures/*.tex",
    "benchmarks/results/*.tex",
    "benchmarks/results/*.pdf",
    "benchmarks/results/*.md",  # with *_run.json: the benchmark dates that date the report (inputs_date)
    "benchmarks/results/*_run.json",
    "figures/*_frames.gif",
]
#: The report's animations: each ``figures/<name>_frames.gif`` (written by a notebook) is unpacked
#: into ``report/anim/<name>/frame-NNN.png`` before each compilation, so no frame is committed.
ANIMATIONS = ("part1", "part2", "bonus")
#: Time stamp of a build whose inputs record no benchmark date (2026-12-14 00:00 UTC).
FALLBACK_EPOCH = 1797206400
MAIN_PAGES, APPENDIX_PAGES = 14, 6  # the brief asks for a concise report
BAD_LOG = [
    r"^! ",
    r"LaTeX Warning: Reference .* undefined",
    r"LaTeX Warning: Citation .* undefined",
    r"LaTeX Warning: There were undefined references",
    r"Package natbib Warning: Citation .* undefined",
    r"Package natbib Warning: There were undefined citations",
    r"Package biblatex Warning: .* undefined",
    r"Warning--I didn't find a database entry",
    r"File `.*' not found",
    r"LaTeX Error",
]


def input_files() -> list[Path]:
    files = {p for g in INPUT_GLOBS for p in ROOT.glob(g)}
    return sorted(files)


def digest() -> str:
    lines = []
    for path in input_files():
        lines.append(f"{hashlib.sha256(path.read_bytes()).hexdigest()}  {path.relative_to(ROOT).as_posix()}")
    return "\n".join(lines) + "\n"


def require_latexmk() -> None:
    if shutil.which("latexmk") is None:
        sys.exit(
            "latexmk not found. Install TeX Live from Debian's packages:\n"
            "  sudo apt-get install -y latexmk lmodern texlive-latex-recommended texlive-latex-extra "
            "texlive-fonts-recommended"
        )


def unpack_animations(folder: Path) -> None:
    """The PNG frames of every animation, from the committed GIFs, under ``folder/anim``."""
    from quadrotor_lib.viz import unpack_frames

    for name in ANIMATIONS:
        unpack_frames(ROOT / "figures" / f"{name}_frames.gif", folder / "anim" / name)


def inputs_date(results: Path = ROOT / "benchmarks" / "results") -> int:
    """The newest benchmark date the inputs record (``| date | 2026-12-18 09:03 UTC |`` rows of the
    benchmark pages, the ``date`` of ``robustness_run.json``), as a Unix time stamp."""
    stamps = []
    texts = [f.read_text() for f in sorted(results.glob("*.md"))] + [
        f.read_text() for f in sorted(results.glob("*_run.json"))]
    for text in texts:
        for m in re.finditer(r"(?:\| date \| |\"date\": \")(\d{4}-\d{2}-\d{2} \d{2}:\d{2})", text):
            when = datetime.datetime.strptime(m.group(1), "%Y-%m-%d %H:%M").replace(tzinfo=datetime.UTC)
            stamps.append(int(when.timestamp()))
    return max(stamps, default=FALLBACK_EPOCH)


def compile_in(folder: Path) -> tuple[int, str]:
    unpack_animations(folder)
    cmd = ["latexmk", "-pdf", "-bibtex", "-interaction=nonstopmode", "-halt-on-error", "-outdir=build", "report.tex"]
    env = {**os.environ, "FORCE_SOURCE_DATE": "1"}
    env.setdefault("SOURCE_DATE_EPOCH", str(inputs_date(folder.parent / "benchmarks" / "results")))
    proc = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, env=env)
    log_path = folder / "build" / "report.log"
    log = log_path.read_text(errors="replace") if log_path.exists() else proc.stdout + proc.stderr
    blg = folder / "build" / "report.blg"
    if blg.exists():  # bibtex's own warnings (missing entries) are not in the LaTeX log
        log += "\n" + blg.read_text(errors="replace")
    return proc.returncode, log


def log_problems(log: str) -> list[str]:
    """Errors, undefined references/citations, missing files, and boxes overfull by > 5 pt."""
    problems = [line for line in log.splitlines() if any(re.search(p, line) for p in BAD_LOG)]
    for match in re.finditer(r"Overfull \\[hv]box \((\d+(?:\.\d+)?)pt too (?:wide|high)\)[^\n]*", log):
        if float(match.group(1)) > 5.0:
            problems.append(match.group(0))
    return problems


def layout_problems(build_dir: Path) -> list[str]:
    """Pages of the main text and the appendix (labels ``sec:appendix`` and ``LastPage`` in the aux file), and
    the printed size of the figures' text."""
    from figure_fonts import check as check_fonts

    aux = (build_dir / "report.aux").read_text(errors="replace")
    label = r"\\newlabel\{(sec:appendix|LastPage)\}\{\{[^}]*\}\{(\d+)\}"
    pages = {m.group(1): int(m.group(2)) for m in re.finditer(label, aux)}
    problems = []
    if len(pages) < 2:
        return ["report.tex lacks the labels sec:appendix and LastPage (package lastpage)"]
    main, appendix = pages["sec:appendix"] - 1, pages["LastPage"] - pages["sec:appendix"] + 1
    if main > MAIN_PAGES:
        problems.append(f"main text of {main} pages (at most {MAIN_PAGES})")
    if appendix > APPENDIX_PAGES:
        problems.append(f"appendix of {appendix} pages (at most {APPENDIX_PAGES})")
    return problems + check_fonts(build_dir / "report.figsizes")


def build() -> None:
    require_latexmk()
    code, log = compile_in(REPORT)
    problems = log_problems(log)
    if code != 0 or problems:
        sys.exit("LaTeX build failed:\n" + "\n".join(problems[:40] or log.splitlines()[-40:]))
    shutil.copy(REPORT / "build" / "report.pdf", REPORT / "report.pdf")
    HASH_FILE.write_text(digest())
    print(f"wrote {REPORT / 'report.pdf'} and {HASH_FILE.name}")


def check() -> None:
    errors = []
    if not (REPORT / "report.pdf").exists():
        errors.append("report/report.pdf is missing: run `make report`")
    if not HASH_FILE.exists() or HASH_FILE.read_text() != digest():
        errors.append("report/report.pdf is stale: its inputs changed since it was built (run `make report`)")
    require_latexmk()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for sub in ("report", "figures", "benchmarks/results"):
            shutil.copytree(ROOT / sub, tmp / sub, ignore=shutil.ignore_patterns("build", "anim", "report.pdf"))
        code, log = compile_in(tmp / "report")
        problems = log_problems(log)
        if code != 0 or problems:
            errors.append("clean LaTeX build failed:\n  " + "\n  ".join(problems[:40] or log.splitlines()[-40:]))
        else:
            errors += layout_problems(tmp / "report" / "build")
    if errors:
        sys.exit("\n".join(errors))
    print("report: clean build OK, committed PDF up to date")


if __name__ == "__main__":
    {"build": build, "check": check}[sys.argv[1] if len(sys.argv) > 1 else "build"]()
