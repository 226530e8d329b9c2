#!/usr/bin/env python3
"""DEM throughput: fesed against LAMMPS on the same settled beds, in the same run.

    .venv/bin/python scripts/bench_dem.py [--sizes 1k,10k,100k] [--steps 1000] [--repeat 1]

The beds (1k, 10k, 100k spheres; Hookean spring-dashpot with history and Coulomb friction,
periodic x/y, frictional wall at z = 0, gravity; the LAMMPS peer's inputs beside the repository, ../shared/bench/lammps) are made
once by the peer's own make_data.sh (about 2 minutes) into results/bench/lammps. Both codes
start from exactly the same particles. Prints particle-steps per second on 1 and 2 ranks,
peak memory per rank, the ratio fesed / LAMMPS and the 2-rank speed-ups of both (medians over
the repeats of back-to-back runs), and writes
results/bench/bench_dem.json. Needs `apt-get install lammps` for the peer (else fesed only).
"""

import argparse
import json
import os
import pathlib
import re
import resource
import shutil
import subprocess
import sys
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
PEER = (REPO / ".." / "shared" / "bench" / "lammps").resolve()
WORK = REPO / "results" / "bench" / "lammps"
SIZES = {"1k": "bed_1k.data", "10k": "bed_10k.data", "100k": "bed_100k.data"}


def worker(data, steps, warmup, skin):
    """Run inside mpirun: time `steps` DEM steps of the bed, print one JSON line on rank 0."""
    sys.path.insert(0, str(PEER))
    import io_data
    import params as P
    from mpi4py import MPI

    from fesed.dem.contact_laws import ContactParameters
    from fesed.dem.simulation import DEMConfig, DEMSimulation
    from fesed.effects import GravityParams
    from fesed.physics.body_forces import Gravity

    comm = MPI.COMM_WORLD
    bed = io_data.read_data(data)
    box = tuple(bed["box"][:, 1] - bed["box"][:, 0])
    contact = ContactParameters(P.KN, P.E_REST, P.MU, P.KT / P.KN, P.GAMMA_T / P.GAMMA_N)
    cfg = DEMConfig(box=box, periodic=(True, True, False), dt=P.DT, contact=contact,
                    walls=((2, 0.0, 1.0),), skin=P.SKIN if skin is None else skin * P.D)
    sim = DEMSimulation(comm, cfg, body_forces=[Gravity(GravityParams(g=P.G), None)])
    pos = bed["pos"] - bed["box"][:, 0]
    sim.add_particles(pos, bed["diam"], bed["dens"], velocities=bed["vel"])
    sim.setup()
    sim.step(warmup)
    comm.Barrier()
    t0 = time.perf_counter()
    sim.step(steps)
    comm.Barrier()
    wall = time.perf_counter() - t0
    n = sim.count()
    rss = comm.allreduce(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, op=MPI.MAX)
    rebuilds = sim.counters["rebuilds"]
    if comm.Get_rank() == 0:
        print("RESULT " + json.dumps({"n": n, "steps": steps, "wall": wall, "rate": n * steps / wall,
                                      "peak_mb_per_rank": rss, "rebuilds": rebuilds}), flush=True)


def env():
    e = dict(os.environ)
    e.update(OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
             OMPI_MCA_rmaps_base_oversubscribe="1")
    return e


def run_fesed(data, ranks, steps, warmup, skin):
    cmd = ["mpirun", "-n", str(ranks), sys.executable, __file__, "--worker", str(data),
           "--steps", str(steps), "--warmup", str(warmup)] + ([] if skin is None else ["--skin", str(skin)])
    out = subprocess.run(cmd, capture_output=True, text=True, env=env(), cwd=REPO)
    for line in out.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError(f"fesed worker failed:\n{out.stdout}\n{out.stderr}")


def run_lammps(data, ranks, steps):
    cmd = ["lmp", "-in", str(PEER / "in.dem"), "-var", "params", str(WORK / "params.lmp"),
           "-var", "data", str(data), "-var", "nsteps", str(steps), "-log", "none"]
    if ranks > 1:
        cmd = ["mpirun", "-n", str(ranks)] + cmd
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, env=env(), cwd=WORK)
    m = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", out.stdout)
    if not m:
        raise RuntimeError(f"LAMMPS failed:\n{out.stdout[-2000:]}\n{out.stderr[-2000:]}")
    loop, _, s, n = float(m.group(1)), int(m.group(2)), int(m.group(3)), int(m.group(4))
    mem = re.findall(r"Per MPI rank memory allocation \(min/avg/max\) = [0-9.]+ \| [0-9.]+ \| ([0-9.]+) Mbytes",
                     out.stdout)
    return {"n": n, "steps": s, "wall": loop, "rate": n * s / loop,
            "peak_mb_per_rank": float(mem[-1]) if mem else None, "process_wall": time.perf_counter() - t0}


def ensure_beds():
    if all((WORK / f).exists() for f in SIZES.values()) and (WORK / "params.lmp").exists():
        return
    WORK.mkdir(parents=True, exist_ok=True)
    print(f"making the benchmark beds in {WORK} with the peer's make_data.sh (about 2 minutes)...", flush=True)
    subprocess.run(["bash", str(PEER / "make_data.sh"), str(WORK)], check=True, env=env())


def median(xs):
    xs = sorted(xs)
    k = len(xs) // 2
    return xs[k] if len(xs) % 2 else 0.5 * (xs[k - 1] + xs[k])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--sizes", default="1k,10k,100k")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--warmup", type=int, default=50)
    ap.add_argument("--repeat", type=int, default=1, help="median of this many runs")
    ap.add_argument("--ranks", default="1,2")
    ap.add_argument("--skin", type=float, default=None,
                    help="fesed's Verlet skin in diameters (default: the peer's 0.2)")
    args = ap.parse_args()
    if args.worker:
        return worker(args.worker, args.steps, args.warmup, args.skin)

    have_lammps = shutil.which("lmp") is not None
    if not have_lammps:
        print("LAMMPS (lmp) not found: `apt-get install -y lammps` to measure the peer; fesed only")
    ensure_beds() if have_lammps else None
    rows = []
    rank_list = list(map(int, args.ranks.split(",")))
    for size in args.sizes.split(","):
        data = WORK / SIZES[size]
        # every repeat runs fesed and LAMMPS back to back on each rank count, and ratios are
        # medians over the repeats' own pairs: this machine's speed drifts by tens of per cent
        # over minutes, so rates measured minutes apart do not compare
        f = {r: [] for r in rank_list}
        l_runs = {r: [] for r in rank_list}
        for _ in range(args.repeat):
            for ranks in rank_list:
                f[ranks].append(run_fesed(data, ranks, args.steps, args.warmup, args.skin))
                if have_lammps:
                    l_runs[ranks].append(run_lammps(data, ranks, args.steps))
        for ranks in rank_list:
            fr = median([r["rate"] for r in f[ranks]])
            lr = median([r["rate"] for r in l_runs[ranks]]) if l_runs[ranks] else None
            pair_ratios = [a["rate"] / b["rate"] for a, b in zip(f[ranks], l_runs[ranks])]
            one = rank_list[0]
            speedups = ([a["rate"] / b["rate"] for a, b in zip(f[ranks], f[one])] if ranks != one else [])
            lammps_speedups = ([a["rate"] / b["rate"] for a, b in zip(l_runs[ranks], l_runs[one])]
                               if ranks != one and l_runs[ranks] else [])
            row = {"size": size, "n": f[ranks][0]["n"], "ranks": ranks, "fesed_rate": fr, "lammps_rate": lr,
                   "ratio": median(pair_ratios) if pair_ratios else None, "pair_ratios": pair_ratios,
                   "speedup": median(speedups) if speedups else None, "speedups": speedups,
                   "lammps_speedup": median(lammps_speedups) if lammps_speedups else None,
                   "lammps_speedups": lammps_speedups,
                   "fesed_peak_mb_per_rank": max(r["peak_mb_per_rank"] for r in f[ranks]),
                   "lammps_mb_per_rank": l_runs[ranks][0]["peak_mb_per_rank"] if l_runs[ranks] else None,
                   "fesed_rebuilds": f[ranks][0]["rebuilds"]}
            rows.append(row)
            ratio = f"{row['ratio']:.2f}x" if row["ratio"] else "-"
            lr_s = f"{lr:.3e}" if lr else "-"
            print(f"N={row['n']:>6d} ranks={ranks}: fesed {fr:.3e} particle-steps/s "
                  f"(peak {row['fesed_peak_mb_per_rank']:.0f} MB/rank), LAMMPS {lr_s}, fesed/LAMMPS {ratio}",
                  flush=True)
    print("\n| N | ranks | fesed [particle-steps/s] | LAMMPS [particle-steps/s] | fesed / LAMMPS "
          "| fesed 2-rank speed-up | LAMMPS 2-rank speed-up | fesed peak MB/rank |")
    print("|---|---|---|---|---|---|---|---|")
    fmt = lambda v, spec: "-" if v is None else format(v, spec)   # noqa: E731
    for row in rows:
        print(f"| {row['n']} | {row['ranks']} | {row['fesed_rate']:.3e} | {fmt(row['lammps_rate'], '.3e')} | "
              f"{fmt(row['ratio'], '.2f')} | {fmt(row['speedup'], '.2f')} | {fmt(row['lammps_speedup'], '.2f')} | "
              f"{row['fesed_peak_mb_per_rank']:.0f} |")
    out = REPO / "results" / "bench" / "bench_dem.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rows, indent=2))
    print(f"\nwrote {out}")


if __name__ == "__main__":
    sys.exit(main())
