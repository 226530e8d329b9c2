"""Drag-law comparison: one particle settling in water-glycerol with each drag law, against
that law's own force balance (the reference fesed prints for every run).

    mpirun -n 2 .venv/bin/python examples/drag_laws.py [--laws stokes,schiller_naumann,di_felice] [--one-way] [--max-steps N]

Prints one line per law, ``law  terminal velocity [m/s]  reference [m/s]  error [%]``: the laws
differ by their Re correction, so their references differ by about 1 % here, while each run
meets its own: to 0.01 % one-way (the DEM alone), to the coupling's accuracy two-way.
"""

import argparse

from mpi4py import MPI

import fesed


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--case", default="cases/sps_water_glycerol.toml")
    ap.add_argument("--laws", default="stokes,schiller_naumann,di_felice")
    ap.add_argument("--one-way", action="store_true", help="the fluid at rest, not solved (seconds)")
    ap.add_argument("--max-steps", type=int, default=None)
    args = ap.parse_args()
    say = print if MPI.COMM_WORLD.Get_rank() == 0 else (lambda *a: None)
    for law in args.laws.split(","):
        case = fesed.load_case(args.case, one_way=args.one_way, **{"effects.drag.law": law, "output.xdmf": False,
                                                                  "output.progress_interval": 0})
        r = fesed.run(case, out=f"results/examples/drag_{law}", max_steps=args.max_steps, log=lambda *a: None)
        say(f"{law:20s} terminal velocity {r.terminal_velocity:.6e} m/s  reference {r.reference_velocity:.6e} m/s  "
            f"error {100 * r.error:.3f} %")


if __name__ == "__main__":
    main()
