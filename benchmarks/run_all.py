#!/usr/bin/env python
"""Run both benchmarks: ``python benchmarks/run_all.py [--quick] [--output-dir DIR]``.

Part 1 (:mod:`bench_sqp`) then Part 2 (:mod:`bench_mpc`), in one process. With ``--quick``
and no ``--output-dir`` both write to one fresh temporary folder (never to
benchmarks/results), so a test can smoke-run them.
"""

from __future__ import annotations

import argparse
import tempfile

import bench_common  # noqa: F401  (before NumPy: pins the BLAS threads, sets sys.path)
import bench_mpc
import bench_sqp


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke run of both (fewer repetitions, 5 seeds)")
    ap.add_argument("--output-dir", default=None, help="where to write (default benchmarks/results, quick: a temp dir)")
    args = ap.parse_args(argv)
    out = args.output_dir
    if args.quick and out is None:
        out = tempfile.mkdtemp(prefix="bench_all_")
    extra = (["--quick"] if args.quick else []) + (["--output-dir", out] if out else [])
    return {"sqp": bench_sqp.main(extra), "mpc": bench_mpc.main(extra)}


if __name__ == "__main__":
    main()
