#!/usr/bin/env bash
# Lint (ruff), then run the test suite on 2 MPI ranks (every test runs on both ranks).
#   bash scripts/test.sh                 # default suite (slow studies excluded)
#   bash scripts/test.sh -m slow         # the slow studies; any pytest arguments pass through
# Rank 0 prints to the terminal; rank 1 writes results/test-logs/rank1.log, whose verdict is
# printed at the end. Fails if any rank fails; the whole run is under a timeout
# (FESED_TEST_TIMEOUT seconds, default 2400).
set -uo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
venv=${FESED_VENV:-.venv}   # scripts/debian13.sh sets .venv13
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export OMPI_MCA_rmaps_base_oversubscribe=1
export PYTHONDONTWRITEBYTECODE=1
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}   # hypre is built with OpenMP: one thread per rank
if [ -x "$venv"/bin/ruff ]; then       # the linter first (pyproject.toml [tool.ruff]); seconds
  "$venv"/bin/ruff check --quiet . || { echo "ruff: lint errors (above)"; exit 1; }
  echo "ruff: clean"
fi
mkdir -p results/test-logs
log=results/test-logs/rank1.log
rm -f "$log"
timeout --kill-after=30 "${FESED_TEST_TIMEOUT:-2400}" \
  mpirun -n 2 bash -c '
    if [ "${OMPI_COMM_WORLD_RANK:-0}" = 0 ]; then
      exec '"$venv"'/bin/python -m pytest --color=no "$@"
    else
      exec '"$venv"'/bin/python -m pytest -q "$@" > '"$log"' 2>&1
    fi' pytest-rank "$@"
rc=$?
if [ -f "$log" ]; then
  echo "rank 1: $(tail -n 1 "$log")"
  if [ $rc -ne 0 ]; then echo "---- rank 1 log (tail) ----"; tail -n 60 "$log"; fi
fi
[ $rc -eq 124 ] && echo "test run timed out after ${FESED_TEST_TIMEOUT:-2400} s"
exit $rc
