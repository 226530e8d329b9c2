"""``python -m fesed study {accuracy-cost, mesh-resolution, figures, all}``: run a study's
sweep (resuming from ``<out>/points.jsonl``) and write its tables and plots to ``<docs>``.

Run it under ``mpirun -n 2``; every rank runs every point (the points are MPI runs), rank 0
prints one progress line per point and writes the files.
"""

import json
import pathlib

from fesed.study import figures, ladders, report
from fesed.study.convergence import pairwise_orders, richardson
from fesed.study.sweep import run_sweep

STUDIES = ("accuracy-cost", "mesh-resolution", "figures", "beds")

#: Why a target is out of reach on a ladder, from the measurements in docs/dem_cfd.md and
#: docs/sph_dem.md (shown beside the cheapest-setting table).
LIMITS = {
    ("sps_water", "dem-cfd"): "the particle's own disturbance of the kernel-averaged velocity sets the floor; "
                              "it falls as R widens, and R is capped by the periodic width (R < L/2)",
    ("sps_water_glycerol", "dem-cfd"): "as in water: the self-disturbance bias falls with R, R < L/2",
    ("sps_air", "dem-cfd"): "one-way only: a periodic-z DEM-CFD fluid is not written (two-way air runs by SPH-DEM)",
    ("cpb_080", "dem-cfd"): "cell-volume porosity (the block's faces on mesh faces): what is left is the fluid's "
                            "approximation of the porosity jump; the kernel point smooths the edges over R (error ~ R/H)",
    ("sps_water", "sph-dem"): "the same self-disturbance bias: it falls as h widens (h/dx) and rises as dx refines "
                              "at fixed h/dx; 2h is capped by L/2",
    ("sps_water_glycerol", "sph-dem"): "as in water: the bias falls with h, 2h < L/2",
    ("sps_air_two_way", "sph-dem"): "as in water: the bias falls with h, 2h < L/2",
    ("cpb_080", "sph-dem"): "the kernel support 2h smooths the block's top and bottom over 2h; the error falls as "
                            "dx refines (2h/H = 0.1 at the default 4 mm / 30)",
}


def _write(path, text):
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def accuracy_cost(comm, out, docs, quick=False, log=print):
    records = run_sweep("accuracy-cost", ladders.accuracy_cost(quick), comm, out, log=log)
    if comm.Get_rank() == 0:
        report.write_csv(records, docs / "accuracy_cost.csv")
        cheapest = report.cheapest_table(records, LIMITS)
        text = ("# Accuracy against cost\n\n"
                f"{_machine(records)} {SEED_COUPLING}\n\n## Cheapest setting per error target\n\n"
                f"{cheapest}\n\n## Every point (* = on the Pareto front of its scene "
                f"and method)\n\n{report.points_table(records)}\n")
        _write(docs / "accuracy_cost.md", text)
        report.plot_error_cost(records, docs / "accuracy_cost.png", "fesed: terminal-velocity error against cost")
        log(f"[study accuracy-cost] wrote {docs / 'accuracy_cost.md'}, .csv, .png")
    return records


#: What limits each bed ladder (docs/beds.md).
BED_LIMITS = {
    ("packed_bed", "dem-cfd"): "cell porosity: the bed's ends on mesh faces, the error is the fluid's at the two "
                               "porosity jumps; the kernel smooths the ends over R",
    ("packed_bed_driven", "sph-dem"): "the kernel porosity of eq 4 is grainy below h = 2 d (Robinson et al. 2014)",
    ("hindered_settling", "dem-cfd"): "the reference is the law's mean field, not the random suspension's exact "
                                      "answer: a few 0.1 % is the arrangement, not the method",
    ("hindered_settling", "sph-dem"): "the kernel porosity around each particle runs above the mean in a random "
                                      "suspension; 2h below half the 1 mm period caps h",
}


def bed_study(comm, out, docs, quick=False, log=print):
    """Error against cost for the bed scenes, both methods (fesed/study/ladders.py ``beds``)."""
    records = run_sweep("beds", ladders.beds(quick), comm, out, log=log)
    if comm.Get_rank() == 0:
        report.write_csv(records, docs / "beds.csv")
        text = ("# Accuracy against cost: beds and suspensions\n\n"
                "Errors: a packed bed's worst flow level against its drag law (Ergun: `cases/packed_bed.toml`, "
                "inlet column, DEM-CFD; `cases/packed_bed_driven.toml`, driven column, SPH-DEM), the periodic "
                "suspension's hindered settling velocity (`cases/hindered_settling.toml`, solid fraction 0.1, "
                "Di Felice) against the drag law's mean field. "
                f"{_machine(records)}\n\n![beds](beds.png)\n\n## Cheapest setting per error target\n\n"
                f"{report.cheapest_table(records, BED_LIMITS)}\n\n## Every point (* = on the Pareto front of its "
                f"scene and method)\n\n{report.points_table(records)}\n")
        _write(docs / "beds.md", text)
        report.plot_error_cost(records, docs / "beds.png", "fesed: bed and suspension errors against cost",
                               ylabel="error against the drag law [%]")
        log(f"[study beds] wrote {docs / 'beds.md'}, .csv, .png")
    return records


#: How every study run couples (fesed/study/sweep.py ``COMMON``).
SEED_COUPLING = ("Every run reads the fluid as solved, as the seed couples (`numerics.self_disturbance = 'none'`; "
                 "the main job takes its sphere's own disturbance out, docs/dem_cfd.md).")


def _machine(records):
    ranks = sorted({r["ranks"] for r in records})
    return (f"{len(records)} runs on {', '.join(map(str, ranks))} MPI rank(s); cost = wall time x ranks "
            "(core-seconds), peak memory = the sum over ranks of each rank's peak resident set during the run.")


def mesh_resolution(comm, out, docs, quick=False, log=print):
    """The FEM fluid alone (manufactured solution) and the coupled single-particle case."""
    from fesed.verification.manufactured import load_mesh, manufactured

    rank = comm.Get_rank()
    say = log if rank == 0 else (lambda *a, **k: None)
    cells = (1e-3, 8e-4) if quick else (5e-4, 4e-4, 3.2e-4)
    mesh_dir = pathlib.Path(out) / "meshes"
    done = pathlib.Path(out) / "manufactured.json"           # finished meshes, so a rerun resumes
    known = json.loads(done.read_text()) if rank == 0 and done.exists() else {}
    known = comm.bcast(known, root=0)
    mms = []
    for h in cells:
        row = known.get(repr(h))
        if row is None:
            mesh, _, facets = load_mesh(comm, h, directory=str(mesh_dir))
            row = manufactured(comm, mesh, facets, "A", "picard")
            row["h"] = h
            known[repr(h)] = row
            if rank == 0:
                done.parent.mkdir(parents=True, exist_ok=True)
                done.write_text(json.dumps(known, indent=1) + "\n")
        mms.append(row)
        say(f"[study mesh-resolution] manufactured solution h = {h:g} m: {row['dofs']} dofs, velocity L2 "
            f"{row['u']:.3e}, H1 {row['h1']:.3e}, pressure L2 {row['p']:.3e}")
    hs = [r["h"] for r in mms]
    orders = {k: pairwise_orders(hs, [r[k] for r in mms]) for k in ("u", "h1", "p")}
    coupled = run_sweep("mesh-resolution", ladders.mesh_resolution(quick), comm, out, log=log)
    v = [r["terminal_velocity"] for r in coupled]
    ratio = coupled[0]["value"] / coupled[1]["value"]
    v0, p = richardson(v, ratio) if len(v) >= 3 else (None, None)
    result = {"manufactured": mms, "manufactured_orders": orders, "coupled": coupled,
              "coupled_order": p, "coupled_extrapolated": v0,
              "coupled_extrapolated_error": None if v0 is None else abs(v0 - coupled[0]["reference"]) / coupled[0]["reference"]}
    if rank == 0:
        _write(docs / "mesh_resolution.json", json.dumps(result, indent=1, default=str) + "\n")
        _write(docs / "mesh_resolution.md", _mesh_text(result))
        log(f"[study mesh-resolution] wrote {docs / 'mesh_resolution.md'}")
    return result


def _mesh_text(res):
    lines = ["# Mesh-resolution study\n", "## FEM fluid alone: manufactured solution (variable porosity, model A, "
             "Picard convection; fesed/verification/manufactured.py)\n",
             "| h [m] | dofs | velocity L2 | order | velocity H1 | order | pressure L2 | order |",
             "|---|---|---|---|---|---|---|---|"]
    o = res["manufactured_orders"]
    for i, r in enumerate(res["manufactured"]):
        def od(k):
            return "-" if i == 0 else f"{o[k][i - 1]:.2f}"
        lines.append(f"| {r['h']:g} | {r['dofs']} | {r['u']:.3e} | {od('u')} | {r['h1']:.3e} | {od('h1')} | "
                     f"{r['p']:.3e} | {od('p')} |")
    lines += ["", "Expected orders (Taylor-Hood P2-P1): 3, 2, 2.", "",
              "## Coupled: two-way single particle in water-glycerol, DEM-CFD, kernel radius R = 2 mm held fixed\n",
              "| h [m] | dofs | terminal velocity [m/s] | error vs eq 18 [%] | wall [s] |", "|---|---|---|---|---|"]
    for r in res["coupled"]:
        lines.append(f"| {r['cell_size']:g} | {r['fluid_dofs']} | {r['terminal_velocity']:.6e} | "
                     f"{100 * r['error']:.3f} | {r['wall_s']:.1f} |")
    if res["coupled_extrapolated"] is not None:
        lines += ["", f"Observed order {res['coupled_order']:.2f}; Richardson-extrapolated terminal velocity "
                  f"{res['coupled_extrapolated']:.6e} m/s, {100 * res['coupled_extrapolated_error']:.3f} % from eq 18: "
                  "the mesh-converged error at this R is the kernel's self-disturbance bias, not a mesh error."]
    elif len(res["coupled"]) >= 3:
        lines += ["", "The terminal velocity does not converge monotonically on these meshes: no order observed."]
    return "\n".join(lines) + "\n"


def figure_set(comm, out, docs, log=print):
    pts = ladders.figure_points()
    every = [p for group in pts.values() for p in group]
    records = run_sweep("figures", every, comm, out, log=log)
    by_key = {r["key"]: r for r in records}
    if comm.Get_rank() == 0:
        sel = {name: [by_key[p.key] for p in group] for name, group in pts.items()}
        figures.figure1(sel["fig1"], docs / "fig1_sps_velocity.png")
        figures.figure2(sel["fig2"], docs / "fig2_error_vs_re.png")
        figures.figure4(sel["fig4"], docs / "fig4_block_porosity.png")
        figures.figure5(sel["fig5"], docs / "fig5_time_step_ratio.png")
        report.write_csv(records, docs / "figures.csv")
        _write(docs / "figures.md", "# The seed's figures, run by fesed\n\n" + _figure_text(sel) + "\n\n"
               "## Points behind the figures\n\nThese runs measure error; their wall times are "
               "not a cost study (that is accuracy_cost.md, run alone on the machine).\n\n"
               + report.points_table(records) + "\n")
        log(f"[study figures] wrote {docs}/fig1_sps_velocity.png, fig2_error_vs_re.png, fig4_block_porosity.png, "
            "fig5_time_step_ratio.png")
    return records


def _figure_text(sel):
    def pct(r):
        return "-" if r is None or r["error"] is None else f"{100 * r['error']:.3g}"

    lines = [SEED_COUPLING, "", "![seed Fig 1](fig1_sps_velocity.png)", "",
             "| Fig 1 run | DEM-CFD error [%] | SPH-DEM error [%] |", "|---|---|---|"]
    for scene in ("sps_air", "sps_water", "sps_water_glycerol"):
        one = next((r for r in sel["fig1"] if r["scene"] == scene and r["one_way"]), None)
        dem = next((r for r in sel["fig1"] if r["scene"] == scene and not r["one_way"] and r["method"] == "dem-cfd"), None)
        sph = next((r for r in sel["fig1"] if r["scene"].startswith(scene) and not r["one_way"]
                    and r["method"] == "sph-dem"), None)
        lines.append(f"| {scene}, one-way | {pct(one)} | (same DEM run) |")
        lines.append(f"| {scene}, two-way | {pct(dem) if dem else 'not possible (periodic z)'} | {pct(sph)} |")
    lines += ["", "![seed Fig 2](fig2_error_vs_re.png)", "",
              "| Fig 2: particle density [kg/m3] | law | Re | DEM-CFD error [%] | SPH-DEM error [%] |",
              "|---|---|---|---|---|"]
    for r in (r for r in sel["fig2"] if r["method"] == "dem-cfd"):
        twin = next((s for s in sel["fig2"] if s["method"] == "sph-dem" and s["drag_law"] == r["drag_law"]
                     and s["value"] == r["value"]), None)
        lines.append(f"| {r['value']:g} | {r['drag_law']} | {r['reynolds']:.3g} | {pct(r)} | {pct(twin)} |")
    lines += ["", "![seed Fig 4](fig4_block_porosity.png)", "",
              "| Fig 4: porosity | DEM-CFD v/v(eq 20) | SPH-DEM v/v(eq 20) |", "|---|---|---|"]
    for eps in ladders.POROSITIES:
        row = {r["method"]: r for r in sel["fig4"] if figures.block_porosity(r["scene"]) == eps}
        cell = {m: "-" if m not in row or row[m]["terminal_velocity"] is None else
                f"{row[m]['terminal_velocity'] / row[m]['reference']:.4f}"
                + ("" if row[m].get("on_plateau", True) else " (no plateau)") for m in ("dem-cfd", "sph-dem")}
        lines.append(f"| {eps:g} | {cell['dem-cfd']} | {cell['sph-dem']} |")
    lines += ["", "![seed Fig 5](fig5_time_step_ratio.png)", "",
              "| Fig 5: fluid step / DEM step | water error [%] | water-glycerol error [%] |", "|---|---|---|"]
    for ratio in sorted({r["value"] for r in sel["fig5"]}):
        row = {r["scene"]: r for r in sel["fig5"] if r["value"] == ratio}
        lines.append(f"| {ratio:g} | {pct(row.get('sps_water'))} | {pct(row.get('sps_water_glycerol'))} |")
    return "\n".join(lines)


def run(name, comm, out="results/study", docs="docs/study", quick=False, log=print):
    out, docs = pathlib.Path(out), pathlib.Path(docs)
    if name in ("accuracy-cost", "all"):
        accuracy_cost(comm, out, docs, quick, log)
    if name in ("mesh-resolution", "all"):
        mesh_resolution(comm, out, docs, quick, log)
    if name in ("figures", "all"):
        figure_set(comm, out, docs, log)
    if name in ("beds", "all"):
        bed_study(comm, out, docs, quick, log)


