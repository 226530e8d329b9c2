"""Run the hard-case suite (fesed/stability.py) and table what each case measured: wall time
and the largest value of every bounded quantity, with its bound.

    mpirun -n 2 .venv/bin/python scripts/stability_report.py [--all] [--only NAME ...] [--out results/stability]

Without ``--all`` the slow cases (10^4-particle bed, long SPH) are left out. Writes
``<out>/hard_cases.json`` (one record per case) and ``<out>/hard_cases.md``; rank 0 prints the table.
"""

import argparse
import json
import pathlib
import time

from fesed.parallel import load_case_collective, world
from fesed.run import run_case
from fesed.stability import GROWTH_LIMIT, HARD_CASES, measure

CASES = pathlib.Path(__file__).resolve().parents[1] / "cases"


def _fmt(v):
    if isinstance(v, float):
        return f"{v:.3g}"
    if isinstance(v, (tuple, list)):
        return "/".join(map(str, v))
    return str(v)


def table(records):
    lines = ["| case | ranks | wall [s] | finite | max speed / bound | KE max / bound | solid volume err | "
             "continuity resid | p growth | rho growth | momentum decay err | why |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        m = r["measured"]
        lines.append(
            f"| {r['name']} | {m['ranks']} | {m['wall_time']:.1f} | {m['finite']} | "
            f"{m['max_speed']:.3g} / {m['speed_bound']:.3g} | {m['kinetic_energy_max']:.3g} / "
            f"{m['kinetic_energy_bound']:.3g} | {_fmt(m.get('solid_volume_error_max', '–'))} | "
            f"{_fmt(m.get('continuity_residual_max', '–'))} | {_fmt(m.get('pressure_growth', '–'))} | "
            f"{_fmt(m.get('density_growth', '–'))} | {_fmt(m.get('momentum_decay_error', '–'))} | {r['why']} |")
    return "\n".join(lines) + (f"\n\nGrowth = largest disturbance over the last third of the run / over the middle "
                               f"third (bound {GROWTH_LIMIT}).\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--all", action="store_true", help="include the slow cases")
    ap.add_argument("--only", nargs="*", default=None, help="run only these cases")
    ap.add_argument("--out", default="results/stability")
    args = ap.parse_args()
    comm = world()
    rank = comm.Get_rank()
    out = pathlib.Path(args.out)
    chosen = [c for c in HARD_CASES if (args.all or not c.slow) and (args.only is None or c.name in args.only)]
    records = []
    for k, hc in enumerate(chosen, 1):
        if rank == 0:
            print(f"[hard cases] {k}/{len(chosen)} {hc.name}: {hc.why} ...", flush=True)
        start = time.perf_counter()
        case = load_case_collective(CASES / hc.case, list(hc.overrides), comm)
        summary = run_case(case, comm, out=out / hc.name, log=lambda *a, **kw: None)
        comm.Barrier()
        if rank == 0:
            m = measure(summary, out / hc.name, case)
            records.append({"name": hc.name, "case": hc.case, "sets": list(hc.sets), "why": hc.why, "measured": m})
            print(f"[hard cases] {hc.name} done in {time.perf_counter() - start:.1f} s: {m}", flush=True)
    if rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        (out / "hard_cases.json").write_text(json.dumps(records, indent=1, default=str) + "\n")
        text = table(records)
        (out / "hard_cases.md").write_text(text)
        print(text)


if __name__ == "__main__":
    main()
