"""Mesh-resolution study of the main job: the two-way single particle in water (DEM-CFD) on a
ladder of cell sizes, the kernel radius held fixed, each run against seed eq 18.

    mpirun -n 2 .venv/bin/python examples/mesh_resolution.py [--cells 1e-3,7.07e-4,5e-4] [--max-steps N]

Prints one line per cell size, ``h [m]  dofs  terminal velocity [m/s]  error [%]  wall [s]``,
then the observed order of the terminal velocity's change when there are three sizes.
"""

import argparse
import math

from mpi4py import MPI

import fesed


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", default="cases/sps_water.toml")
    ap.add_argument("--cells", default="1e-3,7.07e-4,5e-4", help="cell sizes [m], comma-separated")
    ap.add_argument("--radius", type=float, default=2e-3, help="kernel radius [m], held fixed")
    ap.add_argument("--max-steps", type=int, default=None)
    args = ap.parse_args()
    comm, say = MPI.COMM_WORLD, print if MPI.COMM_WORLD.Get_rank() == 0 else (lambda *a: None)
    rows = []
    for h in (float(v) for v in args.cells.split(",")):
        case = fesed.load_case(args.case, **{"numerics.cell_size": h, "numerics.kernel_width": args.radius,
                                             "output.xdmf": False, "output.progress_interval": 0})
        r = fesed.run(case, out=f"results/examples/mesh_h{h:g}", max_steps=args.max_steps, log=lambda *a: None)
        rows.append((h, r.diagnostics["fluid_dofs"], r.terminal_velocity, r.error, r.wall_time))
        say(f"h = {h:.3e} m  dofs {rows[-1][1]:7d}  terminal velocity {r.terminal_velocity:.6e} m/s  "
            f"error {100 * r.error:.3f} %  wall {r.wall_time:.1f} s")
    if len(rows) >= 3:
        (h0, _, v0, _, _), (h1, _, v1, _, _), (_, _, v2, _, _) = rows[:3]
        if (v1 - v2) * (v0 - v1) > 0:
            say(f"observed order {math.log(abs(v0 - v1) / abs(v1 - v2)) / math.log(h0 / h1):.2f}")
    comm.Barrier()


if __name__ == "__main__":
    main()
