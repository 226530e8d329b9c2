"""Running a case: the orchestration behind ``python -m fesed run``.

Until the DEM (issue 3) and the fluid solvers exist, a run builds the effects the case
names, computes the case's analytic reference and says plainly that nothing was simulated.
"""

import dataclasses
import pathlib
import time

import numpy as np

from fesed import __version__
from fesed.config.schema import Single
from fesed.effects import build_effects, describe_effects
from fesed.references import settling_history, settling_reference
from fesed.results import ResultsFolder, versions

NOT_SIMULATED = ("the DEM (issue 3) and the fluid solvers (issues 4-6) are not implemented yet: "
                 "no particle or fluid was simulated; this run reports the analytic reference only")


def results_directory(case, out=None):
    return pathlib.Path(out or case.output.directory or pathlib.Path("results") / case.name)


def run_case(case, comm, out=None, max_steps=None, log=print):
    """Run ``case`` on ``comm``; returns the summary dict (the same on every rank)."""
    start = time.perf_counter()
    rank, size = comm.Get_rank(), comm.Get_size()
    say = log if rank == 0 else (lambda *a, **k: None)
    folder = ResultsFolder(results_directory(case, out), rank)

    say(f"fesed {__version__}: case '{case.name}' ({case.source}) on {size} rank(s)")
    for line in describe_effects(case):
        say(f"  effect {line}")
    effects = build_effects(case)

    counters = {"fluid_solves": 0, "dem_steps": 0}
    diagnostics = {"simulated": False, "note": NOT_SIMULATED}
    say(f"NOTE: {NOT_SIMULATED}")

    ref = settling_reference(case)
    if ref is not None:
        diagnostics["reference"] = ref
        say(f"analytic reference ({ref['kind']}, drag law '{ref['drag_law']}'): "
            f"terminal velocity {ref['terminal_velocity']:.6e} m/s, tau_p {ref['relaxation_time']:.4e} s, "
            f"Re {ref['reynolds']:.4g}, Ar {ref['archimedes']:.4g}")
        if isinstance(case.particles.arrangement, Single):
            dt = case.output.sample_interval or case.numerics.dt or ref["relaxation_time"] / 10
            n = int(round(case.numerics.t_end / dt))
            if max_steps is not None:
                n = min(n, max_steps)
            t = np.arange(n + 1) * dt
            v = settling_history(case, t)
            series = folder.timeseries("reference.csv", ["t [s]", "v_reference [m/s]", "v/v_t [-]"])
            for ti, vi in zip(t, v):
                series.append(float(ti), float(vi), float(vi / ref["terminal_velocity"]))
            series.close()
    else:
        say("this scene has no analytic settling reference (it needs gravity and drag, "
            "and a single particle or a block)")

    summary = {
        "case": dataclasses.asdict(case),
        "effects": list(case.effect_names),
        "effects_described": describe_effects(case),
        "built_effects": sorted(effects),
        "versions": versions(),
        "ranks": size,
        "wall_time": time.perf_counter() - start,
        "counters": counters,
        "diagnostics": diagnostics,
    }
    folder.write_json("summary.json", summary)
    say(f"results: {folder.path}/summary.json")
    return summary
