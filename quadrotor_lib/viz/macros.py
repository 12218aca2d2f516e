r"""LaTeX macros for the report, so its text quotes generated numbers.

Each generator (a notebook, a benchmark script) writes one file of
``\newcommand{\Name}{value}`` lines with :func:`write_macros`; the report ``\input``\ s
them all. Two files defining the same name would stop LaTeX with "Command already
defined", so :func:`write_macros` refuses a name that another macro file already holds
(:class:`MacroClashError`), naming the file. :func:`read_macros` parses a file back.

Printed numbers must not depend on the last bits of floating-point arithmetic, which differ
between CPUs (another SIMD kernel, another summation order): a residual, an error or a
deviation under the solver's tolerance is printed as a bound by :func:`format_bound`, a signed
quantity that is zero up to rounding (a lowest altitude) at a fixed resolution by
:func:`format_fixed`. ``tests/test_outputs.py`` fails on any committed output or macro that
still prints a rounding-level number.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from pathlib import Path

__all__ = ["MACRO_GLOB", "MacroClashError", "write_macros", "read_macros", "format_bound", "format_fixed"]

#: File names of the generated macro files, searched by the clash check.
MACRO_GLOB = "*_macros.tex"
_NAME = re.compile(r"[A-Za-z]+")
_LINE = re.compile(r"^\\newcommand\{\\([A-Za-z]+)\}\{(.*)\}$")


class MacroClashError(ValueError):
    """A macro name is already defined by another generated macro file."""


def format_bound(value: float, floor: float, fmt: str = ".1e") -> str:
    """A non-negative measure (error, residual, deviation) as text that rounding cannot change.

    Returns ``value`` formatted with ``fmt`` when it is at least ``floor``, else ``"< floor"``
    (e.g. ``"< 1e-09"``; siunitx's ``\\num`` and ``\\qty`` typeset the comparator). Choose
    ``floor`` below the tolerance the value is judged by and far above rounding noise.
    """
    value, floor = float(value), float(floor)
    if not (math.isfinite(floor) and floor > 0):
        raise ValueError(f"floor must be a positive finite number, got {floor!r}")
    if math.isnan(value):
        raise ValueError("value must be a number, got NaN")
    return f"{value:{fmt}}" if abs(value) >= floor else f"< {floor:.0e}"


def format_fixed(value: float, resolution: float) -> str:
    """``value`` rounded to ``resolution`` (a power of ten) in fixed point, never as ``-0``.

    For signed quantities that are zero up to rounding, e.g. a lowest altitude of -8.6e-13 m
    printed in mm at ``resolution=1e-3`` is ``"0.000"``.
    """
    resolution = float(resolution)
    if not (math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"resolution must be a positive finite number, got {resolution!r}")
    digits = max(0, -math.floor(math.log10(resolution) + 1e-9))
    return f"{round(float(value), digits) + 0.0:.{digits}f}"


def read_macros(path: str | Path) -> dict[str, str]:
    r"""The macros of a file written by :func:`write_macros`, in file order.

    Parameters
    ----------
    path : str or Path
        A file of ``\newcommand{\Name}{value}`` lines (other lines are ignored).

    Returns
    -------
    dict of str to str
        Macro name (without the backslash) to its value, as written.
    """
    found = (_LINE.match(line) for line in Path(path).read_text().splitlines())
    return {m.group(1): m.group(2) for m in found if m}


def _clashes(path: Path, names: Iterable[str], check: Iterable[str | Path]) -> dict[str, Path]:
    files: set[Path] = set()
    for place in check:
        place = Path(place)
        files |= set(place.glob(MACRO_GLOB)) if place.is_dir() else ({place} if place.exists() else set())
    names = set(names)
    clash: dict[str, Path] = {}
    for other in sorted(files, key=lambda f: f.resolve()):
        if other.resolve() == path.resolve():
            continue
        for name in sorted(names & set(read_macros(other))):
            clash.setdefault(name, other)
    return clash


def write_macros(
    path: str | Path,
    values: Mapping[str, str | float | int],
    header: str = "",
    *,
    check: Iterable[str | Path] | None = None,
) -> Path:
    r"""Write one ``\newcommand{\Name}{value}`` line per entry of ``values`` to ``path``.

    Floats should be formatted by the caller (pass strings) so the text shows the
    intended precision; values are written as given, so LaTeX special characters must
    be escaped by the caller.

    Parameters
    ----------
    path : str or Path
        Output file; its directory is created if missing. The file is rewritten whole.
    values : mapping of str to str, float or int
        Macro names (letters only, without the backslash) and their values.
    header : str
        Text of the first, comment line after "Generated file, do not edit." (e.g. the
        generating script).
    check : iterable of str or Path, optional
        Other macro files, or folders whose ``*_macros.tex`` files are searched, that
        must not define any of these names; default the folder of ``path``. ``path``
        itself is never counted (it is being rewritten).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        If a name is not made of letters only.
    MacroClashError
        If another macro file already defines one of the names (the message names both).
    """
    path = Path(path)
    for name in values:
        if not _NAME.fullmatch(name):
            raise ValueError(f"macro name {name!r} must contain letters only")
    clash = _clashes(path, values, [path.parent] if check is None else check)
    if clash:
        where = ", ".join(f"\\{name} (in {other})" for name, other in clash.items())
        raise MacroClashError(f"{path}: macros already defined by another generated file: {where}")
    lines = [f"% Generated file, do not edit. {header}".rstrip()]
    lines += [f"\\newcommand{{\\{name}}}{{{value}}}" for name, value in values.items()]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path
