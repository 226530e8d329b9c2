"""Run the hard-case suite (fesed/verification/hard_cases.py) and table what each case measured: wall time
and the largest value of every bounded quantity, with its bound.

    mpirun -n 2 .venv/bin/python scripts/stability_report.py [--all] [--only NAME ...] [--merge] [--measure]
                                                              [--out results/stability] [--docs docs/stability]

Without ``--all`` the slow cases (h = d, 10^4-particle bed, long SPH, the sediment) are left out;
``--only`` runs the cases it names, slow or not (a name that is not a hard case is an error).
Writes ``<docs>/hard_cases.json`` (one record per case) and ``<docs>/hard_cases.md``; rank 0 prints
the table. ``--merge``: the cases run replace their records in the existing ``hard_cases.json``,
the others stay (records of cases no longer in the suite are dropped). ``--measure``: run nothing, measure
the runs already in ``<out>/<case name>/`` (refused where the case their summary.json records is not the
hard case's as it is now).
"""

import argparse
import dataclasses
import json
import pathlib
import time

from fesed.config import CaseError
from fesed.parallel import load_case_collective, world
from fesed.runs.case import run_case
from fesed.verification.hard_cases import GROWTH_LIMIT, HARD_CASES, OSCILLATION_LIMIT, hard_case, measure

CASES = pathlib.Path(__file__).resolve().parents[1] / "cases"


def _fmt(v):
    if isinstance(v, float):
        return f"{v:.3g}"
    if isinstance(v, (tuple, list)):
        return "/".join(map(str, v))
    return str(v)


def _drift(record, m):
    """The plateau drift, with its bound where the case has one."""
    if "plateau_drift" not in m:
        return "–"
    bound = hard_case(record["name"]).drift       # every record is of a case in HARD_CASES (main)
    return _fmt(m["plateau_drift"]) + ("" if bound is None else f" / {bound:g}")


def _about(m):
    """The SPH density's growth about its mean, where the run recorded it."""
    g = m.get("density_growth_about_mean")
    return "" if g is None else f" ({_fmt(g)} about the mean)"


def table(records):
    lines = ["| case | particles | ranks | wall [s] | finite | max speed / bound [m/s] | KE max / bound [J] | "
             "solid volume err | continuity resid | growth (p or rho) | oscillation (p or rho) | plateau drift | "
             "momentum decay err | why |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    refused = []
    for r in records:
        if "refused" in r:
            refused.append(f"- **{r['name']}** ({r['why']}): refused by the advisor before it ran: `{r['refused']}`")
            continue
        m = r["measured"]
        growth = m.get("pressure_growth", m.get("density_growth"))
        oscillation = m.get("pressure_oscillation", m.get("density_oscillation"))
        lines.append(
            f"| {r['name']} | {r['particles']} | {m['ranks']} | {m['wall_time']:.1f} | {m['finite']} | "
            f"{m['max_speed']:.3g} / {m['speed_bound']:.3g} | {m['kinetic_energy_max']:.3g} / "
            f"{m['kinetic_energy_bound']:.3g} | {_fmt(m.get('solid_volume_error_max', '–'))} | "
            f"{_fmt(m.get('continuity_residual_max', '–'))} | {_fmt('–' if growth is None else growth)}{_about(m)} | "
            f"{_fmt('–' if oscillation is None else oscillation)} | {_drift(r, m)} | "
            f"{_fmt(m.get('momentum_decay_error', '–'))} | "
            f"{r['why']} |")
    return "\n".join(lines) + (f"\n\nGrowth: the disturbance per unit particle speed, largest over the last third of "
                               f"the run / over the middle third (bound {GROWTH_LIMIT}); oscillation: its largest "
                               f"second difference over the last third / its largest value (bound {OSCILLATION_LIMIT})"
                               "; SPH-DEM: of the density deviation, in brackets of its part about the fluid's mean "
                               "density (a uniform offset, which exerts no force).\n\n" + "\n".join(refused) + "\n")


def _finished_run(folder, case):
    """The summary.json of a run of ``case`` in ``folder``; SystemExit if there is none or it ran another case."""
    path = folder / "summary.json"
    if not path.exists():
        raise SystemExit(f"--measure: no finished run in {folder} (no summary.json)")
    summary = json.loads(path.read_text())
    want = json.loads(json.dumps(dataclasses.asdict(case), default=str))
    ran = summary["case"]
    differ = sorted(k for k in set(want) | set(ran) if k != "source" and want.get(k) != ran.get(k))
    if differ:
        raise SystemExit(f"--measure: {folder} ran another case than the hard case's (differs in: {', '.join(differ)})")
    return summary


def select(only, include_slow):
    """The hard cases to run: those named in ``only`` (slow or not), else the fast ones and, with
    ``include_slow``, the slow ones. A name that is not a hard case is a ValueError."""
    if only is not None:
        try:
            named = {hard_case(name).name for name in only}
        except KeyError as err:
            raise ValueError(f"--only: {err.args[0]}") from None
        return [c for c in HARD_CASES if c.name in named]
    return [c for c in HARD_CASES if include_slow or not c.slow]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--all", action="store_true", help="include the slow cases")
    ap.add_argument("--only", nargs="*", default=None, help="run only these cases (slow ones too)")
    ap.add_argument("--merge", action="store_true", help="keep the other cases' records of hard_cases.json")
    ap.add_argument("--measure", action="store_true", help="measure the finished runs in --out, run nothing")
    ap.add_argument("--out", default="results/stability", help="the runs")
    ap.add_argument("--docs", default="docs/stability", help="the table (md, json)")
    args = ap.parse_args()
    comm = world()
    rank = comm.Get_rank()
    out = pathlib.Path(args.out)
    try:                  # on every rank, before any collective
        chosen = select(args.only, args.all)
    except ValueError as err:
        ap.error(str(err))
    records = []
    for k, hc in enumerate(chosen, 1):
        if rank == 0:
            print(f"[hard cases] {k}/{len(chosen)} {hc.name}: {hc.why} ...", flush=True)
        start = time.perf_counter()
        case = load_case_collective(CASES / hc.case, list(hc.overrides), comm)
        if hc.refused:
            try:
                run_case(case, comm, out=out / hc.name, log=lambda *a, **kw: None)
            except CaseError as err:
                if rank == 0:
                    records.append({"name": hc.name, "case": hc.case, "sets": list(hc.sets), "why": hc.why,
                                    "refused": str(err).replace(str(CASES.parent) + "/", "")})
                    print(f"[hard cases] {hc.name}: refused as expected: {err}", flush=True)
                continue
            raise RuntimeError(f"{hc.name}: the advisor did not refuse it")
        if args.measure:
            summary = _finished_run(out / hc.name, case)
        else:
            summary = run_case(case, comm, out=out / hc.name, log=lambda *a, **kw: None)
        comm.Barrier()
        if rank == 0:
            m = measure(summary, out / hc.name, case, hc.plateau, hc.plateau_of)
            records.append({"name": hc.name, "case": hc.case, "sets": list(hc.sets), "why": hc.why, "measured": m,
                            "particles": summary["diagnostics"]["particles"]})
            print(f"[hard cases] {hc.name} done in {time.perf_counter() - start:.1f} s: {m}", flush=True)
    if rank == 0:
        docs = pathlib.Path(args.docs)
        docs.mkdir(parents=True, exist_ok=True)
        if args.merge and (docs / "hard_cases.json").exists():
            new = {r["name"]: r for r in records}
            old = {r["name"]: r for r in json.loads((docs / "hard_cases.json").read_text())}
            records = [new.get(c.name, old.get(c.name)) for c in HARD_CASES if c.name in new or c.name in old]
        (docs / "hard_cases.json").write_text(json.dumps(records, indent=1, default=str) + "\n")
        text = table(records)
        (docs / "hard_cases.md").write_text("# Hard cases (scripts/stability_report.py)\n\n" + text)
        print(text)


if __name__ == "__main__":
    main()
