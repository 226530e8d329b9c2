#!/usr/bin/env python3
"""Make (and cache in meshes/) the gmsh column mesh of a case, or of given sizes.

    .venv/bin/python scripts/make_mesh.py cases/sps_water.toml
    .venv/bin/python scripts/make_mesh.py --size 4e-3 4e-3 6e-3 --cell 5e-4 [--periodic 1 1 0]
"""

import argparse
import sys

from fesed.fem.mesh import column_mesh_file


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", nargs="?")
    ap.add_argument("--size", type=float, nargs=3)
    ap.add_argument("--cell", type=float)
    ap.add_argument("--periodic", type=int, nargs=3, default=(1, 1, 0))
    args = ap.parse_args()
    if args.case:
        from fesed.config import load_case

        case = load_case(args.case)
        size, cell, periodic = case.domain.size, case.numerics.cell_size, case.domain.periodic
    elif args.size and args.cell:
        size, cell, periodic = args.size, args.cell, tuple(bool(p) for p in args.periodic)
    else:
        ap.error("give a case file, or --size and --cell")
    print(column_mesh_file(size, cell, periodic))
    return 0


if __name__ == "__main__":
    sys.exit(main())
