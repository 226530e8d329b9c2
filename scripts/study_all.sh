#!/usr/bin/env bash
# Regenerate every study table and figure of the README on 2 MPI ranks:
#   bash scripts/study_all.sh            # resumes from results/study/points.jsonl
# Writes docs/study/*.{md,csv,png,json}. About an hour on a 2-core machine from scratch.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
exec mpirun -n "${RANKS:-2}" .venv/bin/python -m fesed study all "$@"
