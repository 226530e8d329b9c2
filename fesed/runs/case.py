"""Running a case: advise, pick the method's stepper, drive it, write summary.json.

A run builds exactly the effects the case names. With ``two_way`` the fluid is solved and
coupled to the DEM (fesed/runs/dem_cfd.py, DEM-CFD); without it the fluid is at rest and never
solved (one-way, fesed/runs/one_way.py), and summary.json's ``counters.fluid_solves`` says 0.
With ``numerics.method = "sph-dem"`` a two-way scene's fluid is SPH instead (fesed/runs/sph_dem.py);
a one-way scene is the same DEM run for both methods.
"""

import dataclasses
import pathlib
import time

from fesed import __version__
from fesed.advisor import check
from fesed.effects import build_effects, describe_effects
from fesed.output.results import ResultsFolder, versions
from fesed.runs.driver import drive

ONE_WAY = "one-way scene (no two_way effect): the fluid is at rest and not solved; particles by the DEM"


def results_directory(case, out=None):
    return pathlib.Path(out or case.output.directory or pathlib.Path("results") / case.name)


def method_stepper(case, effects):
    """The stepper class of a case's method (imported only when it runs)."""
    if "two_way" not in effects:
        from fesed.runs.one_way import OneWay

        return OneWay
    if case.numerics.method == "sph-dem":
        from fesed.runs.sph_dem import SPHDEM

        return SPHDEM
    from fesed.runs.dem_cfd import DEMCFD

    return DEMCFD


def run_case(case, comm, out=None, max_steps=None, log=print, restart=False):
    """Run ``case`` on ``comm``; returns the summary dict (the same on every rank).
    ``restart``: resume from the last checkpoint in the results folder (fesed/output/checkpoint.py)."""
    start = time.perf_counter()
    rank, size = comm.Get_rank(), comm.Get_size()
    say = log if rank == 0 else (lambda *a, **k: None)
    say(f"fesed {__version__}: case '{case.name}' ({case.source}) on {size} rank(s)")
    for line in describe_effects(case):
        say(f"  effect {line}")
    findings = check(case, log=say)           # a refusal stops every rank here, before any output
    if restart:                               # so does a missing or foreign checkpoint
        from fesed.output.checkpoint import Checkpoints

        Checkpoints(results_directory(case, out), comm, case, fresh=False).verify()
    folder = ResultsFolder(results_directory(case, out), rank)
    effects = build_effects(case)

    stepper_class = method_stepper(case, effects)
    if "two_way" not in effects:
        say(f"NOTE: {ONE_WAY}")
    began = time.perf_counter()
    stepper = stepper_class(case, comm, effects)
    diagnostics = drive(stepper, case, comm, folder, max_steps=max_steps, log=say, restart=restart, start=began)
    counters = {"fluid_solves": diagnostics.get("fluid_steps", 0), "dem_steps": diagnostics["steps"]}

    summary = {
        "case": dataclasses.asdict(case),
        "effects": list(case.effect_names),
        "effects_described": describe_effects(case),
        "built_effects": sorted(effects),
        "advisor": [dataclasses.asdict(f) for f in findings],
        "versions": versions(),
        "ranks": size,
        "folder": str(folder.path),
        "wall_time": time.perf_counter() - start,
        "counters": counters,
        "diagnostics": diagnostics,
    }
    folder.write_json("summary.json", summary)
    say(f"results: {folder.path}/summary.json")
    return summary
