"""SPH fluid throughput: fluid particle-steps per second on 1 and 2 ranks.

A closed column of water (the seed's 4 x 4 x 6 mm, periodic x and y, no-slip walls at z = 0
and z = Lz, 4 layers of wall particles) at rest under the solved hydrostatics, ~1e5 fluid
particles at the default spacing 1e-4 m. Each rank count runs as its own ``mpirun``; after
``--warm`` steps (Numba compilation, first lists) ``--steps`` steps are timed. The figure is
fluid particles x steps / wall time (wall particles are extra work, not counted).

The peer named by the issue, PySPH's WCSPH scheme, runs the same column in the same run
(scripts/peer_pysph_column.py, serial) under the interpreter ``--peer-python`` (default
``.venv-pysph/bin/python``, made by ``bash scripts/setup_pysph.sh``; PySPH needs its own NumPy,
so it does not go into fesed's venv); the ratio printed is fesed on 1 rank over PySPH serial.
Without that interpreter the peer is skipped and the script says so.

    .venv/bin/python scripts/bench_sph.py [--spacing 1e-4] [--steps 10] [--ranks 1,2] [--peer-python PY]

Writes results/bench/bench_sph.{json,md}.
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys

REPO = pathlib.Path(__file__).resolve().parents[1]


def worker(spacing, steps, warm, out):
    import math
    import time

    from mpi4py import MPI

    from fesed.sph.fluid import SPHConfig, SPHFluid

    comm = MPI.COMM_WORLD
    g, H = 9.81, 6e-3
    cfg = SPHConfig(box=(4e-3, 4e-3, H), periodic=(True, True, False), spacing=spacing, density=1000.0,
                    viscosity=8.9e-4, sound_speed=10 * math.sqrt(g * H), body=(0.0, 0.0, -g), density_diffusion=0.1)
    fl = SPHFluid(comm, cfg, hydrostatic=lambda z: 1000.0 * g * (H - z))
    dt = min(fl.time_step_limits().values())
    for _ in range(warm):
        fl.step(dt)
    comm.Barrier()
    t0 = time.perf_counter()
    for _ in range(steps):
        fl.step(dt)
    comm.Barrier()
    wall = time.perf_counter() - t0
    import resource

    peak = comm.allreduce(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, op=MPI.MAX)
    if comm.Get_rank() == 0:
        row = {"ranks": comm.Get_size(), "fluid_particles": fl.n_fluid, "wall_particles": fl.n_wall,
               "steps": steps, "wall_s": wall, "s_per_step": wall / steps,
               "fluid_particle_steps_per_s": fl.n_fluid * steps / wall, "neighbour_rebuilds": fl.rebuilds,
               "peak_mb_per_rank": peak}
        pathlib.Path(out).write_text(json.dumps(row))


def run_peer(a, env):
    """PySPH on the same column (scripts/peer_pysph_column.py): (its row, None), or (None, why not)."""
    py = pathlib.Path(a.peer_python) if a.peer_python else None
    if py is None or not py.exists():
        return None, f"no interpreter with PySPH at {a.peer_python!r} (bash scripts/setup_pysph.sh makes one)"
    cmd = [str(py), str(REPO / "scripts" / "peer_pysph_column.py"), "--spacing", str(a.spacing),
           "--steps", str(a.steps), "--warm", str(a.warm)]
    done = subprocess.run(cmd, env=env, cwd=REPO, capture_output=True, text=True)
    if done.returncode != 0:
        return None, f"the PySPH run failed (exit {done.returncode}): {done.stderr.strip()[-500:]}"
    return json.loads(done.stdout.strip().splitlines()[-1]), None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spacing", type=float, default=1e-4)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--warm", type=int, default=3)
    ap.add_argument("--ranks", default="1,2")
    ap.add_argument("--peer-python", default=str(REPO / ".venv-pysph" / "bin" / "python"),
                    help="interpreter with PySPH for the peer run ('' to skip it)")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        worker(a.spacing, a.steps, a.warm, a.worker)
        return
    env = {**os.environ, "OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1",
           "OMPI_MCA_rmaps_base_oversubscribe": "1", "OMP_NUM_THREADS": "1"}
    out_dir = REPO / "results" / "bench"
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for n in [int(x) for x in a.ranks.split(",")]:
        tmp = out_dir / f".bench_sph_{n}.json"
        cmd = ["mpirun", "-n", str(n), sys.executable, __file__, "--spacing", str(a.spacing), "--steps", str(a.steps),
               "--warm", str(a.warm), "--worker", str(tmp)]
        subprocess.run(cmd, check=True, env=env, cwd=REPO)
        rows.append(json.loads(tmp.read_text()))
        tmp.unlink()
        r = rows[-1]
        print(f"{n} rank(s): {r['fluid_particles']} fluid + {r['wall_particles']} wall particles, "
              f"{r['s_per_step']:.3f} s/step, {r['fluid_particle_steps_per_s']:.3e} fluid particle-steps/s, "
              f"peak {r['peak_mb_per_rank']:.0f} MB/rank", flush=True)
    if len(rows) > 1:
        print(f"speed-up {rows[0]['s_per_step'] / rows[-1]['s_per_step']:.2f}x on {rows[-1]['ranks']} ranks")
    peer, why = run_peer(a, env)
    ratio = None
    if peer is not None:
        ratio = rows[0]["fluid_particle_steps_per_s"] / peer["fluid_particle_steps_per_s"]
        print(f"PySPH WCSPH (serial): {peer['fluid_particles']} fluid + {peer['wall_particles']} wall particles, "
              f"{peer['s_per_step']:.3f} s/step, {peer['fluid_particle_steps_per_s']:.3e} fluid particle-steps/s")
        print(f"ratio fesed ({rows[0]['ranks']} rank) / PySPH serial: {ratio:.2f}x")
    else:
        print("peer: PySPH not run:", why)
    (out_dir / "bench_sph.json").write_text(json.dumps({"rows": rows, "peer": peer, "ratio": ratio, "peer_skipped": why}, indent=1))
    lines = ["| ranks | fluid particles | wall particles | s/step | fluid particle-steps/s | peak MB/rank |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {r['ranks']} | {r['fluid_particles']} | {r['wall_particles']} | {r['s_per_step']:.3f} | "
              f"{r['fluid_particle_steps_per_s']:.3e} | {r['peak_mb_per_rank']:.0f} |" for r in rows]
    if peer is not None:
        lines.append(f"| PySPH WCSPH, serial | {peer['fluid_particles']} | {peer['wall_particles']} | "
                     f"{peer['s_per_step']:.3f} | {peer['fluid_particle_steps_per_s']:.3e} | |")
        lines.append(f"\nratio fesed ({rows[0]['ranks']} rank) / PySPH serial: {ratio:.2f}x")
    else:
        lines.append(f"\npeer: PySPH not run: {why}")
    (out_dir / "bench_sph.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
