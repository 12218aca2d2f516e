"""Committed outputs that another CPU must reproduce hold no rounding-level number.

nbval compares the notebooks' text outputs literally, and the report quotes the generated
macros and tables. A number under a solver's tolerance (a residual of 1.6e-10, a thrust
difference of 4.7e-13 N) keeps only its last bits, which differ between CPUs, so it must be
printed as a bound (:func:`quadrotor_lib.viz.format_bound`) or at a fixed resolution
(:func:`quadrotor_lib.viz.format_fixed`). This scan fails on any number in scientific
notation below 1e-8 in magnitude (a bound, ``< 1e-09``, excepted), and on a negative zero in fixed point, in what nbval
compares (cells without the ``nbval-ignore-output`` tag, after the sanitizer) and in the
generated LaTeX files.
"""

from __future__ import annotations

import configparser
import json
import re
from pathlib import Path

import pytest

from quadrotor_lib.viz import format_bound, format_fixed

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
GENERATED_TEX = sorted((ROOT / "figures").glob("*.tex")) + sorted((ROOT / "benchmarks" / "results").glob("*.tex"))
SCIENTIFIC = re.compile(r"(?<!< )(?<![\w.])[-+]?\d+(?:\.\d+)?[eE][-+]?\d+(?![\w.])")
NEGATIVE_ZERO = re.compile(r"(?<![\w.])-0(?:\.0+)?(?![\d.eE])")
FLOOR = 1e-8


def rounding_level(text: str) -> list[str]:
    """The numbers of ``text`` whose printed digits depend on rounding."""
    tiny = [m.group() for m in SCIENTIFIC.finditer(text) if 0 < abs(float(m.group())) < FLOOR]
    return tiny + [m.group() for m in NEGATIVE_ZERO.finditer(text)]


def _sanitizers() -> list[tuple[re.Pattern, str]]:
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "notebooks" / "sanitize.cfg")
    return [(re.compile(cfg[s]["regex"]), cfg[s]["replace"]) for s in cfg.sections()]


def compared_outputs(path: Path) -> list[tuple[int, str]]:
    """(cell index, text) of every output nbval compares in the notebook at ``path``."""
    subs = _sanitizers()
    found = []
    for k, cell in enumerate(json.loads(path.read_text())["cells"]):
        if cell["cell_type"] != "code" or "nbval-ignore-output" in cell.get("metadata", {}).get("tags", []):
            continue
        for out in cell.get("outputs", []):
            text = "".join(out.get("text", "")) + "".join(out.get("data", {}).get("text/plain", ""))
            for pattern, repl in subs:
                text = pattern.sub(repl, text)
            found.append((k, text))
    return found


def test_the_scan_catches_rounding_noise():
    assert rounding_level("difference 4.7e-13 N, min altitude -8.58e-13 m, -0.000 mm") == ["4.7e-13", "-8.58e-13",
                                                                                            "-0.000"]
    clean = "tolerance 1e-8, cost 280.895276, lowest -0.032 m, 2.7e-06 m, step 1e-09x, residual < 1e-09"
    assert rounding_level(clean) == []


def test_formatters_print_no_rounding_noise():
    assert format_bound(4.7e-13, 1e-9) == "< 1e-09"
    assert format_bound(2.7e-6, 1e-6) == "2.7e-06"
    assert format_fixed(-8.6e-10, 1e-3) == "0.000"
    assert format_fixed(-1.25e-3 * 1e3, 1e-3) == "-1.250"
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="floor"):
            format_bound(1.0, bad)
        with pytest.raises(ValueError, match="resolution"):
            format_fixed(1.0, bad)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_outputs_have_no_rounding_noise(path):
    noisy = [(k, rounding_level(text)) for k, text in compared_outputs(path)]
    noisy = [(k, found) for k, found in noisy if found]
    assert not noisy, f"{path.name}: cells print rounding-level numbers (use viz.format_bound/format_fixed): {noisy}"


@pytest.mark.parametrize("path", GENERATED_TEX, ids=lambda p: p.name)
def test_generated_tex_has_no_rounding_noise(path):
    found = rounding_level(path.read_text())
    assert not found, f"{path.relative_to(ROOT)} quotes rounding-level numbers: {found}"
