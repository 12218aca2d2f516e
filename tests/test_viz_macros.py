"""Tests of the report's LaTeX macro files: round trip and the clash check."""

from __future__ import annotations

import pytest

from quadrotor_lib.viz import MacroClashError, read_macros, write_macros


def test_round_trip(tmp_path):
    values = {"PartOneCost": "280.90", "PartOneIterations": 4, "Rate": "100", "Tiny": "1e-10"}
    path = write_macros(tmp_path / "part1_macros.tex", values, header="notebooks/part1.ipynb")
    text = path.read_text()
    assert text.splitlines()[0] == "% Generated file, do not edit. notebooks/part1.ipynb"
    assert "\\newcommand{\\PartOneCost}{280.90}\n" in text
    assert read_macros(path) == {k: str(v) for k, v in values.items()}


def test_rewriting_the_same_file_is_no_clash(tmp_path):
    write_macros(tmp_path / "a_macros.tex", {"Alpha": "1"})
    write_macros(tmp_path / "a_macros.tex", {"Alpha": "2"})
    assert read_macros(tmp_path / "a_macros.tex") == {"Alpha": "2"}


def test_clash_with_a_sibling_file_raises(tmp_path):
    write_macros(tmp_path / "a_macros.tex", {"Alpha": "1", "Beta": "2"})
    with pytest.raises(MacroClashError, match=r"\\Beta \(in .*a_macros\.tex\)"):
        write_macros(tmp_path / "b_macros.tex", {"Beta": "3", "Gamma": "4"})
    assert not (tmp_path / "b_macros.tex").exists()


def test_clash_check_in_other_folders(tmp_path):
    (tmp_path / "figures").mkdir()
    write_macros(tmp_path / "figures" / "part1_macros.tex", {"Shared": "1"})
    out = tmp_path / "results" / "sqp_macros.tex"
    write_macros(out, {"Shared": "1"})  # default: only the folder of the file is searched
    with pytest.raises(MacroClashError):
        write_macros(out, {"Shared": "1"}, check=[tmp_path / "figures"])
    with pytest.raises(MacroClashError):
        write_macros(out, {"Shared": "1"}, check=[tmp_path / "figures" / "part1_macros.tex"])


@pytest.mark.parametrize("name", ["Part1", "with_underscore", "", "Name Space"])
def test_names_must_be_letters(tmp_path, name):
    with pytest.raises(ValueError, match="letters only"):
        write_macros(tmp_path / "x_macros.tex", {name: "1"})
