"""Running a case: the orchestration behind ``python -m fesed run``.

A run builds exactly the effects the case names. With ``two_way`` the fluid is solved and
coupled to the DEM (fesed/coupled_run.py, DEM-CFD); without it the fluid is at rest and never
solved (one-way, fesed/particle_run.py), and summary.json's ``counters.fluid_solves`` says 0.
With ``numerics.method = "sph-dem"`` a two-way scene's fluid is SPH instead (fesed/sph_run.py);
a one-way scene is the same DEM run for both methods.
"""

import dataclasses
import pathlib
import time

from fesed import __version__
from fesed.advisor import check
from fesed.effects import build_effects, describe_effects
from fesed.results import ResultsFolder, versions

ONE_WAY = "one-way scene (no two_way effect): the fluid is at rest and not solved; particles by the DEM"


def results_directory(case, out=None):
    return pathlib.Path(out or case.output.directory or pathlib.Path("results") / case.name)


def run_case(case, comm, out=None, max_steps=None, log=print, restart=False):
    """Run ``case`` on ``comm``; returns the summary dict (the same on every rank).
    ``restart``: resume from the last checkpoint in the results folder (fesed/checkpoint.py)."""
    start = time.perf_counter()
    rank, size = comm.Get_rank(), comm.Get_size()
    say = log if rank == 0 else (lambda *a, **k: None)
    say(f"fesed {__version__}: case '{case.name}' ({case.source}) on {size} rank(s)")
    for line in describe_effects(case):
        say(f"  effect {line}")
    findings = check(case, log=say)           # a refusal stops every rank here, before any output
    if restart:                               # so does a missing or foreign checkpoint
        from fesed.checkpoint import Checkpoints

        Checkpoints(results_directory(case, out), comm, case, fresh=False).verify()
    folder = ResultsFolder(results_directory(case, out), rank)
    effects = build_effects(case)

    if "two_way" in effects and case.numerics.method == "sph-dem":
        from fesed.sph_run import run_sph

        diagnostics = run_sph(case, comm, effects, folder, max_steps=max_steps, log=say, restart=restart)
        counters = {"fluid_solves": diagnostics["fluid_steps"], "dem_steps": diagnostics["steps"]}
    elif "two_way" in effects:
        from fesed.coupled_run import run_coupled

        diagnostics = run_coupled(case, comm, effects, folder, max_steps=max_steps, log=say, restart=restart)
        counters = {"fluid_solves": diagnostics["fluid_steps"], "dem_steps": diagnostics["steps"]}
    else:
        say(f"NOTE: {ONE_WAY}")
        from fesed.particle_run import run_particles

        diagnostics = run_particles(case, comm, effects, folder, max_steps=max_steps, log=say, restart=restart)
        counters = {"fluid_solves": 0, "dem_steps": diagnostics["steps"]}

    summary = {
        "case": dataclasses.asdict(case),
        "effects": list(case.effect_names),
        "effects_described": describe_effects(case),
        "built_effects": sorted(effects),
        "advisor": [dataclasses.asdict(f) for f in findings],
        "versions": versions(),
        "ranks": size,
        "wall_time": time.perf_counter() - start,
        "counters": counters,
        "diagnostics": diagnostics,
    }
    folder.write_json("summary.json", summary)
    say(f"results: {folder.path}/summary.json")
    return summary
