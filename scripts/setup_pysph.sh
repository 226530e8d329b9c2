#!/usr/bin/env bash
# The PySPH peer of scripts/bench_sph.py, in its own venv (.venv-pysph): PySPH builds against
# its own NumPy, which must not replace the Debian NumPy that dolfinx in .venv is built for.
# Only pre-releases of PySPH exist, hence --pre. Not needed by fesed or its tests.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
[ -x .venv-pysph/bin/python ] || "$PY" -m venv .venv-pysph
.venv-pysph/bin/pip install --quiet --pre pysph
.venv-pysph/bin/python -c "import pysph; print('PySPH', pysph.__version__, 'in .venv-pysph')"
