"""Helpers shared by the benchmark scripts: machine description, formatting, file writers.

Importing this module pins the BLAS thread pools to one thread (unless the variables are
already set). On a small, shared machine a multi-threaded OpenBLAS spins its threads
against the other load: SciPy's SLSQP at N=25 took 3 s with the default threads and
9 ms with one thread here, and IPOPT (MUMPS) was about 1.5x slower. The benchmark
compares single-threaded solvers, so every script imports this module before NumPy.
"""

from __future__ import annotations

import os
import platform
import re
import sys
import tempfile
import time
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
for _name in BLAS_THREAD_VARIABLES:
    os.environ.setdefault(_name, "1")

BENCH_DIR = Path(__file__).resolve().parent
ROOT = BENCH_DIR.parent
RESULTS_DIR = BENCH_DIR / "results"
for _path in (str(ROOT), str(BENCH_DIR)):
    if _path not in sys.path:
        sys.path.insert(0, _path)

PACKAGES = ("numpy", "scipy", "qpsolvers", "clarabel", "osqp", "piqp", "proxsuite", "casadi", "matplotlib")


# ----------------------------------------------------------------------------- output directory
def command_line(doc: str, argv, name: str, quick: str, *options: tuple[str, dict]):
    """The command line of a benchmark script: ``--quick`` (help ``quick``), the script's ``options`` (flag,
    ``add_argument`` keywords), ``--output-dir``; returns the parsed arguments and the output folder
    (:func:`output_directory`, temporary folders named after ``name``)."""
    import argparse

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=quick)
    for flag, kwargs in options:
        ap.add_argument(flag, **kwargs)
    ap.add_argument("--output-dir", default=None, help="where to write (default benchmarks/results, quick: a temp dir)")
    args = ap.parse_args(argv)
    return args, output_directory(args.quick, args.output_dir, f"{name}_")


def output_directory(quick: bool, explicit: str | None, prefix: str) -> Path:
    """``explicit`` if given, a fresh temporary folder for ``--quick``, else benchmarks/results."""
    if explicit:
        out = Path(explicit)
    elif quick:
        out = Path(tempfile.mkdtemp(prefix=prefix))
    else:
        out = RESULTS_DIR
    out.mkdir(parents=True, exist_ok=True)
    return out


# ----------------------------------------------------------------------------- machine
def cpu_model() -> str:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or "unknown"
    for key in ("model name", "Model", "Hardware", "cpu model"):
        m = re.search(rf"^{key}\s*:\s*(.+)$", text, re.MULTILINE)
        if m:
            return m.group(1).strip()
    return platform.processor() or "unknown"


def package_version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def machine_info() -> dict[str, str]:
    """Architecture, CPU, cores, load, Python and package versions, BLAS thread settings."""
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        usable = os.cpu_count() or 1
    try:
        load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        load = "unknown"
    info = {
        "architecture (uname -m)": platform.machine(),
        "cpu model": cpu_model(),
        "cores (os.cpu_count)": str(os.cpu_count()),
        "cores usable (affinity)": str(usable),
        "load average at start (1, 5, 15 min)": load,
        "os": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
    }
    info.update({name: package_version(name) for name in PACKAGES})
    info["BLAS threads"] = ", ".join(f"{v}={os.environ.get(v, '')}" for v in BLAS_THREAD_VARIABLES)
    info["date"] = time.strftime("%Y-%m-%d %H:%M %Z")
    return info


def machine_macros(info: Mapping[str, str]) -> dict[str, str]:
    """The report's machine line from :func:`machine_info`: CPU, usable cores, Python and the timed packages'
    versions, BLAS threads."""
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "") or "default"
    return {"BenchCpu": tex_escape(info["cpu model"]), "BenchCores": info["cores usable (affinity)"],
            "BenchPython": info["python"], "BenchNumpy": info["numpy"], "BenchScipy": info["scipy"],
            "BenchCasadi": info["casadi"], "BenchClarabel": info["clarabel"], "BenchBlasThreads": threads}


def machine_markdown(info: Mapping[str, str]) -> str:
    lines = ["| item | value |", "| --- | --- |"]
    lines += [f"| {k} | {v} |" for k, v in info.items()]
    return "\n".join(lines)


def doc_paragraph(doc: str, skip: int, **values) -> str:
    """A script's docstring from its ``skip``-th blank-line-separated paragraph on, as one Markdown paragraph:
    each ````name```` of ``values`` replaced by its value, the other reST literals in Markdown backticks."""
    text = doc.split("\n\n", skip)[skip]
    for name, value in values.items():
        text = text.replace(f"``{name}``", str(value))
    return text.replace("``", "`").replace("\n", " ").strip()


def write_page(path: Path, lines: list[str], info: Mapping[str, str], started: float) -> None:
    """A result page: ``lines``, then the machine and the wall time since ``started`` (``time.perf_counter()``);
    written to ``path`` and printed."""
    footer = ["## Machine", "", machine_markdown(info), "", f"Wall time: {time.perf_counter() - started:.0f} s.", ""]
    path.write_text("\n".join(lines + footer))
    print(path.read_text())


# ----------------------------------------------------------------------------- numbers
# ----------------------------------------------------------------------------- writers
# (the number formats and table writers live in the library, one source with the notebooks)


# the number formats and table writers live in the library, one source with the notebooks
from quadrotor_lib.viz.tables import (  # noqa: E402, F401  (re-exported: bc.fmt, bc.tex_tabular, ...)
    Column,
    Table,
    fmt,
    macro_value,
    markdown_table,
    tex_escape,
    tex_num,
    tex_tabular,
    write_csv,
)


def write_macros(path: Path, macros: Mapping[str, str], source: str) -> None:
    """Write the macros with the library's writer, refusing a name that another generated
    macro file of the report (figures/*_macros.tex, results/*_macros.tex) defines; a file of
    the same name elsewhere (the committed copy of a ``--quick`` output) does not count."""
    from quadrotor_lib.viz.macros import MACRO_GLOB  # imported late: this module pins BLAS threads before NumPy
    from quadrotor_lib.viz.macros import write_macros as write

    others = [f for d in (ROOT / "figures", RESULTS_DIR) for f in sorted(d.glob(MACRO_GLOB)) if f.name != path.name]
    write(path, macros, header=source, check=others)
