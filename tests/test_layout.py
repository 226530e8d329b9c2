"""The architecture as the imports show it (scripts/import_graph.py): one time loop, steppers
that import no other runner, an advisor that imports numerics and physics only."""

import importlib.util

from tests.conftest import REPO

RUNNERS = {"fesed.runs.one_way", "fesed.runs.dem_cfd", "fesed.runs.sph_dem", "fesed.runs.driver", "fesed.runs.case"}
STEPPERS = {"fesed.runs.one_way", "fesed.runs.dem_cfd", "fesed.runs.sph_dem"}


def graph():
    spec = importlib.util.spec_from_file_location("import_graph", REPO / "scripts" / "import_graph.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.imports()


def test_no_stepper_imports_another_runner():
    g = graph()
    for stepper in STEPPERS:
        assert not set(g[stepper]) & (RUNNERS - {stepper}), stepper


def test_the_advisor_and_the_numerics_import_no_runner():
    g = graph()
    for module, deps in g.items():
        if not module.startswith(("fesed.runs", "fesed.api", "fesed.cli", "fesed.study", "fesed.verification.hard_cases")):
            assert not set(deps) & RUNNERS, module


def test_one_module_holds_the_time_loop():
    """Only the driver schedules samples, checkpoints and progress."""
    g = graph()
    loop_parts = {"fesed.output.checkpoint", "fesed.output.results", "fesed.runs.recorder"}
    holders = {m for m, deps in g.items() if m.startswith("fesed.runs") and set(deps) & loop_parts}
    assert holders == {"fesed.runs.driver"} | ({"fesed.runs.case"} & holders)
    for stepper in STEPPERS:
        assert "fesed.runs.stepper" in g[stepper]
