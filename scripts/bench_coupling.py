"""Two-way DEM-CFD: error against wall time, mesh size and kernel radius.

For each single-particle case (two-way, Stokes drag) and each (cell size h, kernel radius R)
this runs the case under ``mpirun -n RANKS`` and reads its summary.json: the terminal-velocity
error against seed eq 18, the wall time, fluid dofs; every run reads the fluid as solved (the
seed's coupling, ``numerics.self_disturbance = 'none'``). The same scene one-way (``--one-way``)
gives the one-way error and the speed ratio. Constant-porosity blocks run with --cpb.

    .venv/bin/python scripts/bench_coupling.py [--cases sps_water,sps_water_glycerol,sps_air_two_way]
        [--cells 1e-3,5e-4] [--radii 1,2,4] [--ranks 2] [--cpb 0.6,0.7,0.8,0.9]

``--radii`` are multiples of h. Writes results/bench/bench_coupling.{json,md} and error-vs-time
plots (bench_coupling.png) when matplotlib is there.

Scale (``--scale``): the million-particle scene (cases/suspension_million.toml) with N of its
particles in the same column, on P ranks each (4 ranks oversubscribe 2 cores: volumes, not
times). Per run it reports the busiest rank's exchange bytes per fluid step and particle
records, each rank's peak memory, and the time per fluid step split into DEM, coupling, fluid
assembly and solve; results/bench/bench_scale.{json,md}.

    .venv/bin/python scripts/bench_coupling.py --scale 1e3,1e4,1e5,1e6 [--scale-ranks 1,2,4] [--scale-steps 2]
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile

REPO = pathlib.Path(__file__).resolve().parents[1]
TIMEOUT_S = 900
MPI_ENV = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}
SEED = {"sps_air": 0.05, "sps_air_two_way": 0.05, "sps_water": 0.03, "sps_water_glycerol": 0.01}   # seed section 4.1


def run(case, sets, ranks, one_way=False):
    out = tempfile.mkdtemp(prefix="fesed_bench_")
    cmd = ["mpirun", "-n", str(ranks), sys.executable, "-m", "fesed", "run", str(REPO / "cases" / f"{case}.toml"),
           "--out", out, "--set", "output.xdmf=false", "--set", "output.progress_interval=0",
           "--set", "numerics.method=dem-cfd", "--set", "numerics.self_disturbance='none'"]   # the seed's coupling
    for s in sets:
        cmd += ["--set", s]
    if one_way:
        cmd.append("--one-way")
    env = {**os.environ, **MPI_ENV}
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=REPO, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired as err:
        print(f"TIMEOUT after {TIMEOUT_S} s: {' '.join(cmd)}\n{(err.stderr or b'')[-3000:]}", flush=True)
        return None
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}")
    return json.loads((pathlib.Path(out) / "summary.json").read_text())


def row(case, summary, h=None, radius=None):
    d = summary["diagnostics"]
    return {"case": case, "h": h, "radius": radius, "scheme": d.get("porosity_scheme", "kernel"),
            "dofs": d.get("fluid_dofs"), "error": d["terminal_velocity_error"],
            "terminal_velocity": d["terminal_velocity"], "reference": d["terminal_velocity_reference"],
            "wall_s": summary["wall_time"], "fluid_solves": summary["counters"]["fluid_solves"],
            "imbalance": d.get("momentum_exchange_imbalance")}


def table(rows):
    lines = ["| case | h [m] | R [m] | dofs | error [%] | seed [%] | wall [s] | fluid solves |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        seed = SEED.get(r["case"])
        h = "one-way" if r["h"] is None else f"{r['h']:.2e}"
        radius = "-" if r["h"] is None else f"{r['radius']:.2e}" if r["radius"] is not None else "cells"
        lines.append(f"| {r['case']} | {h} | {radius} | "
                     f"{r['dofs'] or '-'} | {100 * r['error']:.3f} | {'-' if seed is None else f'{100 * seed:g}'} | "
                     f"{r['wall_s']:.1f} | {r['fluid_solves']} |")
    return "\n".join(lines)


def plot(rows, path):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    fig, ax = plt.subplots(figsize=(6, 4))
    for case in sorted({r["case"] for r in rows}):
        mine = [r for r in rows if r["case"] == case and r["h"] is not None]
        ax.loglog([r["wall_s"] for r in mine], [100 * max(r["error"], 1e-6) for r in mine], "o-", label=case)
        for r in mine:
            knob = "cells" if r["radius"] is None else f"R={r['radius'] * 1e3:g}mm"
            ax.annotate(f"h={r['h'] * 1e3:g}mm {knob}", (r["wall_s"], 100 * max(r["error"], 1e-6)),
                        fontsize=6)
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("terminal velocity error vs reference [%]")
    ax.set_title("DEM-CFD two-way: accuracy against cost")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


SCALE_CASE = REPO / "cases" / "suspension_million.toml"


def scale_worker(n, steps):
    """One scale run in this MPI job (rank 0 prints its record as JSON)."""
    import time

    from mpi4py import MPI

    from fesed.parallel import load_case_collective
    from fesed.runs.case import run_case
    from fesed.study.memory import PeakMemory

    comm = MPI.COMM_WORLD
    sets = [f"particles.arrangement.count={n}", f"numerics.t_end={steps * 1.56e-4}",
            "output.progress_interval=0", "output.sample_interval=1.0"]
    case = load_case_collective(str(SCALE_CASE), sets, comm)
    out = tempfile.mkdtemp(prefix="fesed_scale_") if comm.Get_rank() == 0 else None
    out = comm.bcast(out)
    start = time.perf_counter()
    with PeakMemory() as mem:
        summary = run_case(case, comm, out=out, log=lambda *a, **k: None)
    wall = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
    peaks = comm.gather(mem.mb)
    if comm.Get_rank() == 0:
        d = summary["diagnostics"]
        k = max(d["fluid_steps"], 1)
        print("SCALE " + json.dumps({
            "particles": n, "ranks": comm.Get_size(), "fluid_steps": d["fluid_steps"], "dofs": d["fluid_dofs"],
            "bytes_per_step": d["exchange_bytes_per_step_max"], "records": d["exchange_records_max"],
            "own_max": d["particles_per_rank_max"], "peak_mb": peaks, "wall_s": wall,
            "dem_s": d["dem_s"] / k, "coupling_s": d["coupling_s"] / k, "assemble_s": d["fluid_assemble_s"] / k,
            "solve_s": d["fluid_solve_s"] / k, "fluid_s": d["fluid_s"] / k}), flush=True)


def scale(counts, ranks, steps):
    rows = []
    env = {**os.environ, **MPI_ENV, "OMPI_MCA_rmaps_base_oversubscribe": "1", "OMP_NUM_THREADS": "1"}
    for n in counts:
        for p in ranks:
            cmd = ["mpirun", "-n", str(p), sys.executable, str(pathlib.Path(__file__).resolve()),
                   "--worker", str(n), "--scale-steps", str(steps)]
            run_ = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=REPO, timeout=3 * TIMEOUT_S)
            line = next((ln for ln in run_.stdout.splitlines() if ln.startswith("SCALE ")), None)
            if run_.returncode != 0 or line is None:
                raise RuntimeError(f"{' '.join(cmd)} failed:\n{run_.stdout[-2000:]}\n{run_.stderr[-2000:]}")
            rows.append(json.loads(line[6:]))
            r = rows[-1]
            print(f"N {n:.0e} P {p}: bytes/step {r['bytes_per_step']:.3e}, records {r['records']}, "
                  f"peak {max(r['peak_mb']):.0f} MB/rank, DEM {r['dem_s']:.2f} s, coupling {r['coupling_s']:.3f} s, "
                  f"assembly {r['assemble_s']:.2f} s, solve {r['solve_s']:.2f} s per step", flush=True)
    return rows


def scale_table(rows):
    """Markdown: per (N, P) the busiest rank's records (and their ratio to 1 rank's), bytes,
    peak memory of each rank and the time split of a fluid step."""
    one = {r["particles"]: r["records"] for r in rows if r["ranks"] == 1}
    lines = ["| N | P | records, busiest rank | vs 1 rank | bytes sent per rank per fluid step | "
             "peak memory per rank [MB] | DEM | coupling | assembly | solve [s per fluid step] |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ratio = f"{r['records'] / one[r['particles']]:.3f}" if one.get(r["particles"]) else "-"
        mem = " / ".join(f"{m:.0f}" for m in r["peak_mb"])
        lines.append(f"| {r['particles']:.0e} | {r['ranks']} | {r['records']} | {ratio} | {r['bytes_per_step']:.3g} | "
                     f"{mem} | {r['dem_s']:.3f} | {r['coupling_s']:.3f} | {r['assemble_s']:.3f} | {r['solve_s']:.3f} |")
    return "\n".join(lines)


def write(name, rows, md):
    """results/bench/NAME.{json,md}; prints the table; returns the folder."""
    out = REPO / "results" / "bench"
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.json").write_text(json.dumps(rows, indent=1))
    (out / f"{name}.md").write_text(md + "\n")
    print(md)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="sps_water,sps_water_glycerol")
    ap.add_argument("--cells", default="1e-3,5e-4")
    ap.add_argument("--radii", default="1,2,4", help="kernel radius in units of h")
    ap.add_argument("--ranks", type=int, default=2)
    ap.add_argument("--cpb", default="", help="block porosities to run (cases cpb_0XX), e.g. 0.6,0.9")
    ap.add_argument("--cpb-schemes", default="cell,kernel",
                    help="porosity schemes for the blocks (kernel: R = the case's kernel_width)")
    ap.add_argument("--scale", default="", help="particle counts of the scale runs, e.g. 1e3,1e5")
    ap.add_argument("--scale-ranks", default="1,2,4")
    ap.add_argument("--scale-steps", type=int, default=2)
    ap.add_argument("--worker", type=float, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker is not None:
        return scale_worker(int(args.worker), args.scale_steps)
    if args.scale:
        rows = scale([int(float(n)) for n in args.scale.split(",")], [int(p) for p in args.scale_ranks.split(",")],
                     args.scale_steps)
        write("bench_scale", rows, scale_table(rows))
        return None
    rows = []
    for case in filter(None, args.cases.split(",")):
        one = run(case, [], args.ranks, one_way=True)
        if one is None:
            continue
        rows.append(row(case, one))
        print(f"{case} one-way: error {100 * rows[-1]['error']:.4f} %, wall {rows[-1]['wall_s']:.2f} s", flush=True)
        for h in map(float, args.cells.split(",")):
            for k in map(float, args.radii.split(",")):
                radius = k * h
                if radius > 2e-3 + 1e-12:           # at most half the 4 mm period
                    continue
                s = run(case, [f"numerics.cell_size={h}", f"numerics.kernel_width={radius}"], args.ranks)
                if s is None:
                    continue
                rows.append(row(case, s, h, radius))
                r = rows[-1]
                print(f"{case} h={h:g} R={radius:g}: dofs {r['dofs']}, error {100 * r['error']:.3f} %, "
                      f"wall {r['wall_s']:.1f} s ({r['wall_s'] / one['wall_time']:.0f}x one-way)", flush=True)
    for eps in filter(None, args.cpb.split(",")):
        name = f"cpb_{round(100 * float(eps)):03d}"
        for scheme in filter(None, args.cpb_schemes.split(",")):
            s = run(name, [f"numerics.porosity_scheme={scheme}"], args.ranks)
            if s is None:
                continue
            d = s["diagnostics"]
            rows.append(row(name, s, d["cell_size"], d["kernel_radius"]))
            print(f"{name} ({scheme}): error {100 * rows[-1]['error']:.2f} %, wall {rows[-1]['wall_s']:.1f} s",
                  flush=True)
    out = write("bench_coupling", rows, table(rows))
    png = plot(rows, out / "bench_coupling.png")
    if png:
        print(f"plot: {png}")


if __name__ == "__main__":
    main()
