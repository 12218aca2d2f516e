"""Export of results for the report: LaTeX macros, so the text quotes generated numbers."""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

__all__ = ["write_macros"]


def write_macros(path: str | Path, values: Mapping[str, str | float | int], header: str = "") -> Path:
    r"""Write ``\newcommand{\Name}{value}`` lines to ``path`` (names must be letters only).

    Floats should be formatted by the caller (pass strings) so the text shows the
    intended precision.
    """
    path = Path(path)
    lines = [f"% Generated file, do not edit. {header}".rstrip()]
    for name, value in values.items():
        if not re.fullmatch(r"[A-Za-z]+", name):
            raise ValueError(f"macro name {name!r} must contain letters only")
        lines.append(f"\\newcommand{{\\{name}}}{{{value}}}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path
