"""The number formats and the column-spec table writer of ``quadrotor_lib.viz.tables``."""

import csv

from quadrotor_lib.viz import Column, Table, fmt, tex_num


def test_formats():
    assert fmt(0.012345) == "0.0123"
    assert fmt(1.5e-7) == "1.50e-07"
    assert fmt(True) == "yes" and fmt(None) == "n/a" and fmt(7) == "7"
    assert tex_num(1.5e-7) == "$1.50\\times10^{-7}$"
    assert tex_num(-2.0) == "$-2.00$"
    assert tex_num(float("nan")) == "--"


ROWS = [{"name": "a_1", "t": 1.2345, "n": 3, "note": "x"}, {"name": "b", "t": 0.5, "n": 10, "note": "y"}]
TABLE = Table([Column("name", "name", text=str, tex=lambda s: s.replace("_", "\\_")),
               Column("time [ms]", "t"),
               Column("count", "n", text=str, tex=None),
               Column("per item", lambda r: r["t"] / r["n"], text=None)])


def test_markdown_has_the_text_columns_only():
    lines = TABLE.markdown(ROWS).splitlines()
    assert lines[0] == "| name | time [ms] | count |"
    assert lines[2] == "| a_1 | 1.23 | 3 |"
    assert len(lines) == 2 + len(ROWS)


def test_tabular_has_the_tex_columns_and_groups():
    tex = TABLE.tabular([ROWS[:1], [["\\multicolumn{3}{l}{heading}"], ROWS[1]]])
    assert "\\begin{tabular}{lrr}" in tex
    assert "name & time [ms] & per item \\\\" in tex  # default header: the LaTeX columns' names, as LaTeX
    assert "a\\_1 & 1.23 & 0.411 \\\\" in tex
    assert "\\multicolumn{3}{l}{heading} \\\\" in tex  # a row of strings is written as it is
    assert tex.count("\\midrule") == 2  # under the header, between the groups


def test_tex_columns_reorder_and_header_override():
    t = Table(TABLE.columns, tex_columns=[TABLE.columns[1], TABLE.columns[0]], tex_header=[["T", "N"], ["[ms]", ""]])
    tex = t.tabular([ROWS])
    assert "T & N \\\\\n[ms] &  \\\\" in tex
    assert "1.23 & a\\_1 \\\\" in tex


def test_write_all_three(tmp_path):
    TABLE.write(ROWS, md=tmp_path / "t.md", tex=tmp_path / "t.tex", csv=tmp_path / "t.csv", csv_fields=["name", "n"])
    assert (tmp_path / "t.md").read_text().startswith("| name |")
    assert "\\bottomrule" in (tmp_path / "t.tex").read_text()
    with open(tmp_path / "t.csv") as f:
        assert list(csv.DictReader(f)) == [{"name": "a_1", "n": "3"}, {"name": "b", "n": "10"}]
