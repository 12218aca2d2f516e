#!/usr/bin/env bash
# The checks of `make test` after set-up and lint, run so that they write nothing the repository tracks:
#   1. the report's checks, on the inputs as they are in the tree (before any test runs);
#   2. pytest (tests/, every output under pytest's tmp_path);
#   3. nbval on the notebooks, their figures, GIFs, tables and macros written to a temporary
#      folder ($QUADROTOR_FIGURES, read by quadrotor_lib.viz.figures_dir), not to figures/;
#   4. the working tree after the run against the tree before it: any file the run created,
#      changed or deleted (tracked, or untracked and not ignored) fails the run.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
NOTEBOOKS=(notebooks/part1_trajectory_optimization.ipynb notebooks/part2_mpc.ipynb notebooks/bonus_positive_altitude.ipynb)

# What the tree holds besides the commit: status lines and a hash of each listed file's content.
tree_state() {
  git status --porcelain=v1 --untracked-files=all | LC_ALL=C sort
  git ls-files -z --modified --others --exclude-standard | LC_ALL=C sort -z | xargs -0 -r sha256sum 2>/dev/null || true
}
in_git=false
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then in_git=true; fi
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
$in_git && tree_state > "$scratch/before"

"$VENV/bin/python" tools/check_numbers.py report/report.tex
"$VENV/bin/python" tools/report.py check
"$VENV/bin/pytest" tests -q -p no:cacheprovider
QUADROTOR_FIGURES="$scratch/figures" "$VENV/bin/pytest" --nbval --nbval-sanitize-with notebooks/sanitize.cfg \
  -p no:cacheprovider "${NOTEBOOKS[@]}" -q

if $in_git; then
  tree_state > "$scratch/after"
  if ! diff -u "$scratch/before" "$scratch/after" > "$scratch/diff"; then
    echo "The tests changed the working tree (they must write nothing the repository tracks):" >&2
    cat "$scratch/diff" >&2
    exit 1
  fi
  echo "working tree unchanged by the tests"
else
  echo "not a git checkout: the working-tree check is skipped"
fi
