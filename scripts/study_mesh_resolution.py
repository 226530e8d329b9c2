"""Mesh-resolution study: observed orders of the FEM fluid on a manufactured
solution, and the coupled single particle's terminal velocity with its observed order and
Richardson-extrapolated value.

    mpirun -n 2 .venv/bin/python scripts/study_mesh_resolution.py [--quick] [--out results/study] [--docs docs/study]

The same as ``python -m fesed study mesh-resolution``.
"""

import sys

from fesed.cli import main

if __name__ == "__main__":
    sys.exit(main(["study", "mesh-resolution", *sys.argv[1:]]))
