#!/usr/bin/env python3
"""Fluid solver cost: a volume-averaged NS time step against plain Taylor-Hood Stokes, same run.

    .venv/bin/python scripts/bench_fluid.py [--sizes 1e-3,5e-4,2.5e-4] [--big 1.6e-4]
                                            [--steps 3] [--solver iterative]

For each cell size of the seed's 4 x 4 x 6 mm column (periodic x, y) on 1 and 2 ranks (the
``--big`` size on 2 ranks only): Taylor-Hood dofs, assembly and solve wall time per step
(mean of ``--steps`` timed steps after one warm-up step, the porosity wave moving by SHIFT of
the column a step, so the preconditioner is kept and set up again as in a run; with ``--repeat`` the fastest of
that many runs, since this machine's speed drifts by tens of percent; a size's 1- and 2-rank
points run back to back and the 2-rank speed-up is the median of those pairs), Krylov iterations per step,
peak memory, and the same mesh solved as a plain Taylor-Hood Stokes time step (eps = 1, no
convection, no exchange, same dt and BDF2) with the same solver, so the cost of the volume
averaging is a ratio; the steady Stokes solve (no mass term, the hardest case for the Schur
preconditioner) is reported beside it. The VANS step is the one
the coupled runs take: model A, BDF2, Oseen convection, a variable porosity field (0.5-0.9),
momentum exchange beta = 1e5 kg/(m^3 s) with a particle velocity field, gravity, dt = 1e-3 s.
Each (size, ranks) point is its own mpirun process, so peak memory is that point's. Also per
point: the assembly's cost per cell (core-microseconds) and the step's memory-bandwidth floor
(:func:`bandwidth_floor`, against STREAM's "add" measured on every rank at once) and the
step's fraction of it. Writes results/bench/bench_fluid.{json,md}; the targets are checked at
the end.
"""

import argparse
import json
import os
import pathlib
import resource
import statistics
import subprocess
import sys
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
OUT = REPO / "results" / "bench"
BOX = (4e-3, 4e-3, 6e-3)
SHIFT = 0.02          # the porosity wave's move per step, as a fraction of the column height


def worker(h, steps, solver, steady_max_dofs):
    """Run inside mpirun: time the VANS step and the Stokes solve; one JSON line on rank 0."""
    import numpy as np
    from dolfinx import fem
    from mpi4py import MPI

    from fesed.fem.mesh import column_mesh, column_mesh_file
    from fesed.fem.vans import FluidTerms, VANSSolver

    comm = MPI.COMM_WORLD
    t0 = time.perf_counter()
    path = column_mesh_file(BOX, h, (True, True, False), comm)
    mesh, _, facets = column_mesh(comm, BOX, h, path=path)
    t_mesh = time.perf_counter() - t0

    def porosity(X, shift=0.0):
        return 0.7 + 0.2 * np.sin(2 * np.pi * X[0] / BOX[0]) * np.cos(2 * np.pi * X[1] / BOX[1]) \
            * np.cos(np.pi * (X[2] / BOX[2] - shift))

    terms = FluidTerms(density=1000.0, viscosity=8.9e-4, inertia=True, bdf_order=2, convection="oseen",
                       porosity=True, exchange=True)
    vans = VANSSolver(mesh, facets, BOX, terms, gravity=(0.0, 0.0, -9.81), solver=solver,
                      options_prefix="bench_vans_")
    vans.eps.interpolate(porosity)
    vans.start_porosity()
    vans.beta.x.array[:] = 1e5
    vans.set_particle_velocity((0.0, 0.0, -1e-3))

    def moved(k):                     # the porosity wave moves by 1/50 of the column a step
        vans.eps.interpolate(lambda X: porosity(X, SHIFT * k))
        return vans.step(1e-3)

    infos = [moved(k) for k in range(steps + 1)][1:]
    dofs = vans.dofs
    floor = bandwidth_floor(comm, vans, statistics.median(i.iterations for i in infos))
    cells = mesh.topology.index_map(3).size_global
    vans.destroy()

    plain = VANSSolver(mesh, facets, BOX, FluidTerms(density=1000.0, viscosity=8.9e-4, inertia=True),
                       gravity=(0.0, 0.0, -9.81), source=fem.Constant(mesh, np.array([10.0, 0.0, 0.0])),
                       solver=solver, options_prefix="bench_stokes_")
    stokes = [plain.step(1e-3) for _ in range(steps + 1)][1:]
    plain.destroy()
    still = None
    if dofs <= steady_max_dofs:
        steady = VANSSolver(mesh, facets, BOX, FluidTerms(density=1000.0, viscosity=8.9e-4),
                            source=fem.Constant(mesh, np.array([10.0, 0.0, -9810.0])), solver=solver,
                            options_prefix="bench_steady_")
        still = steady.solve()
        steady.destroy()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    peak, total = comm.allreduce(rss, op=MPI.MAX), comm.allreduce(rss)
    floor_s, bandwidth = floor_seconds(comm, floor[0])        # after the peak memory: its arrays are large
    mean = statistics.mean
    row = {"h": h, "ranks": comm.Get_size(), "dofs": dofs, "mesh_s": t_mesh,
           "assemble_s": mean(i.assemble_s for i in infos), "solve_s": mean(i.solve_s for i in infos),
           "iterations": mean(i.iterations for i in infos),
           "stokes_assemble_s": mean(i.assemble_s for i in stokes), "stokes_solve_s": mean(i.solve_s for i in stokes),
           "stokes_iterations": mean(i.iterations for i in stokes),
           "steady_stokes_s": still.assemble_s + still.solve_s if still else float("nan"),
           "steady_stokes_iterations": still.iterations if still else -1,
           "peak_mb_per_rank": peak, "peak_mb_total": total, "cells": cells,
           "floor_s": floor_s, "bandwidth_gb_s": bandwidth / 1e9, "nonzeros": floor[1]}
    row["step_s"] = row["assemble_s"] + row["solve_s"]
    row["floor_fraction"] = row["floor_s"] / row["step_s"]
    row["assemble_us_per_cell"] = row["assemble_s"] * comm.Get_size() / cells * 1e6     # core-us
    row["ratio_vs_stokes"] = row["step_s"] / (row["stokes_assemble_s"] + row["stokes_solve_s"])
    if comm.Get_rank() == 0:
        print("RESULT " + json.dumps(row), flush=True)


def stream_bandwidth(n=1 << 24, repeat=5):
    """[B/s] this core's memory bandwidth by STREAM's "add" (a = b + c, 24 B per element), best of
    ``repeat``; every rank measures at once, so ranks that share a memory bus share it here too."""
    import numpy as np

    b, c = np.random.rand(n), np.random.rand(n)
    a = np.empty(n)
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        np.add(b, c, out=a)
        best = min(best, time.perf_counter() - t)
    return 24.0 * n / best


def bandwidth_floor(comm, vans, iterations):
    """(bytes on this rank, matrix non-zeros) of one VANS step: the bytes no implementation of
    this algorithm can avoid streaming (:func:`floor_seconds` divides them by the bandwidth).
    They are the matrix written once by the assembly (8 B a non-zero, plus the 4 B position of
    each element entry), and per Krylov iteration one product with the whole operator (12 B a
    non-zero: value and column) and the velocity block's symmetric SOR sweeps (each reads it twice).
    Vectors, the pressure block's multigrid and the preconditioner set-up are left out, so the
    floor is below anything reachable."""
    from petsc4py import PETSc

    from fesed.fem.vans import TIME_STEP_VELOCITY_PC

    local = PETSc.Mat.InfoType.LOCAL
    nnz = vans.A.getInfo(local)["nz_used"]
    velocity = vans.ksp.getPC().getFieldSplitSubKSP()[0].getOperators()[0]
    nnz_uu = velocity.getInfo(local)["nz_used"]
    entries = vans._fast.entries if vans._fast is not None else 0
    sweeps = TIME_STEP_VELOCITY_PC["fieldsplit_u_pc_sor_its"]
    bytes_ = 8.0 * nnz + 4.0 * entries + iterations * (12.0 * nnz + sweeps * 24.0 * nnz_uu)
    return bytes_, comm.allreduce(nnz)


def floor_seconds(comm, bytes_):
    """(the busiest rank's bytes over its measured bandwidth [s], the lowest bandwidth [B/s])."""
    from mpi4py import MPI

    comm.Barrier()
    bw = stream_bandwidth()
    return comm.allreduce(bytes_ / bw, op=MPI.MAX), comm.allreduce(bw, op=MPI.MIN)


def run_point(h, ranks, steps, solver, timeout, steady_max_dofs):
    # no oversubscription flag: with it Open MPI does not bind ranks to cores, and a 2-rank step
    # at 135k dofs measured 2.30 s instead of 1.87 s
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1")
    cmd = ["mpirun", "-n", str(ranks), sys.executable, __file__, "--worker", str(h),
           "--steps", str(steps), "--solver", solver, "--steady-max-dofs", str(steady_max_dofs)]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=REPO, timeout=timeout)
    for line in out.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError(f"benchmark point h={h}, ranks={ranks} failed:\n{out.stdout[-2000:]}\n{out.stderr[-4000:]}")


def steady(row, fmt, missing):
    """The steady-Stokes columns of a row, or dashes where it was not solved."""
    if row["steady_stokes_iterations"] < 0:
        return missing.format("-", "").rstrip()
    return fmt.format(row["steady_stokes_s"], row["steady_stokes_iterations"])


def exponent(a, b, key):
    """p in key ~ dofs^p between the rows a and b."""
    import math

    return math.log(b[key] / a[key]) / math.log(b["dofs"] / a["dofs"])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="1e-3,5e-4,2.5e-4", help="cell sizes [m] for 1 and 2 ranks")
    ap.add_argument("--big", default="1.6e-4", help="cell sizes [m] for 2 ranks only ('' for none)")
    ap.add_argument("--steps", type=int, default=10,
                    help="timed steps per point (after one warm-up); a multiple of PC_REUSE's age")
    ap.add_argument("--solver", default="iterative", choices=("iterative", "mumps"))
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per point")
    ap.add_argument("--repeat", type=int, default=1,
                    help="run each point this many times and keep the fastest (the machine's speed drifts)")
    ap.add_argument("--steady-max-dofs", type=int, default=200000,
                    help="solve the steady Stokes comparison only up to this many dofs")
    ap.add_argument("--worker", type=float, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker is not None:
        return worker(args.worker, args.steps, args.solver, args.steady_max_dofs)

    sizes = [float(s) for s in args.sizes.split(",") if s]
    big = [float(s) for s in args.big.split(",") if s]
    # a size's 1- and 2-rank points run back to back in every repeat, so that the speed-up can
    # be taken pair by pair (this machine's speed drifts by tens of percent over minutes)
    points = [(h, r) for h in sizes for r in (1, 2)] + [(h, 2) for h in big]
    runs = {p: [] for p in points}
    for _ in range(args.repeat):
        for h, r in points:
            runs[(h, r)].append(run_point(h, r, args.steps, args.solver, args.timeout, args.steady_max_dofs))
    rows = []
    print(f"{'ranks':>5} {'h [m]':>8} {'dofs':>8} {'assemble':>9} {'solve':>8} {'step':>8} {'its':>4} "
          f"{'Stokes':>8} {'its':>4} {'ratio':>6} {'MB/rank':>8} {'steady':>8} {'its':>4}", flush=True)
    for h, r in points:
        row = min(runs[(h, r)], key=lambda x: x["step_s"])
        row["step_s_all"] = [x["step_s"] for x in runs[(h, r)]]
        if r == 2 and (h, 1) in runs:
            row["speedup_pairs"] = [a["step_s"] / b["step_s"] for a, b in zip(runs[(h, 1)], runs[(h, 2)])]
        rows.append(row)
        stokes = row["stokes_assemble_s"] + row["stokes_solve_s"]
        print(f"{r:>5} {h:>8.2e} {row['dofs']:>8} {row['assemble_s']:>8.2f}s {row['solve_s']:>7.2f}s "
              f"{row['step_s']:>7.2f}s {row['iterations']:>4.0f} {stokes:>7.2f}s {row['stokes_iterations']:>4.0f} "
              f"{row['ratio_vs_stokes']:>6.2f} {row['peak_mb_per_rank']:>8.0f} {steady(row, '{:>7.2f}s {:>4}', '{:>8} {:>4}')}",
              flush=True)

    by = {(r["ranks"], r["h"]): r for r in rows}
    checks = []
    one = by.get((1, 2.5e-4))
    if one:
        checks.append((f"step at {one['dofs']} dofs on 1 core <= 1.5 s", f"{one['step_s']:.2f} s", one["step_s"] <= 1.5))
        checks.append(("assembly per cell (1 core)", f"{one['assemble_us_per_cell']:.1f} us", None))
        checks.append(("bandwidth floor / step (1 core)",
                       f"{one['floor_s']:.3f} s / {one['step_s']:.3f} s = {one['floor_fraction']:.2f} "
                       f"at {one['bandwidth_gb_s']:.1f} GB/s", None))
    two = by.get((2, 2.5e-4))
    if one and two:
        s = statistics.median(two["speedup_pairs"])
        checks.append(("2-rank speed-up at 135k dofs >= 1.7 (median of back-to-back pairs)",
                       f"{s:.2f} (pairs {', '.join(f'{x:.2f}' for x in two['speedup_pairs'])})", s >= 1.7))
    two_rows = sorted((r for r in rows if r["ranks"] == 2), key=lambda r: r["dofs"])
    small = [r for r in two_rows if r["dofs"] >= 15000]
    if len(small) >= 2:
        lo, hi = small[0], small[-1]
        e = exponent(lo, hi, "solve_s")
        checks.append((f"solve time ~ N^p from {lo['dofs']} to {hi['dofs']} dofs (2 ranks), p <= 1.15",
                       f"p = {e:.2f}", e <= 1.15))
    one_rows = sorted((r for r in rows if r["ranks"] == 1 and r["dofs"] >= 15000), key=lambda r: r["dofs"])
    if len(one_rows) >= 2:
        e = exponent(one_rows[0], one_rows[-1], "solve_s")
        checks.append((f"solve time ~ N^p from {one_rows[0]['dofs']} to {one_rows[-1]['dofs']} dofs (1 rank)",
                       f"p = {e:.2f}", None))
    print()
    for name, value, ok in checks:
        verdict = "" if ok is None else ("met" if ok else "NOT met")
        print(f"  {name}: {value} {verdict}")

    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "bench_fluid.json").write_text(json.dumps({"rows": rows, "checks": checks, "solver": args.solver,
                                                      "date": time.strftime("%Y-%m-%d %H:%M")}, indent=1))
    lines = ["| ranks | h [m] | dofs | assemble [s] | solve [s] | step [s] | iterations | assembly [core-us/cell] | "
             "floor [s] | floor/step | Stokes step [s] | VANS/Stokes | peak MB/rank | steady Stokes [s] (iterations) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['ranks']} | {r['h']:.2e} | {r['dofs']} | {r['assemble_s']:.2f} | {r['solve_s']:.2f} | "
                     f"{r['step_s']:.2f} | {r['iterations']:.0f} | {r['assemble_us_per_cell']:.1f} | "
                     f"{r['floor_s']:.3f} | {r['floor_fraction']:.2f} | "
                     f"{r['stokes_assemble_s'] + r['stokes_solve_s']:.2f} | "
                     f"{r['ratio_vs_stokes']:.2f} | {r['peak_mb_per_rank']:.0f} | "
                     f"{steady(r, '{:.2f} ({})', '{} {}')} |")
    (OUT / "bench_fluid.md").write_text("\n".join(lines) + "\n")
    print(f"\nwrote {OUT / 'bench_fluid.md'}")


if __name__ == "__main__":
    main()
