"""Every case file in cases/ loads and runs a few steps (smoke test with a step limit).

Two-way cases run 2 fluid steps on the coarsest column (h = 1 mm, R = 2 mm; a narrow column at its own;
h = 2 mm, R = 4 mm in a column longer than 2 cm): their own resolution is measured by
scripts/bench_coupling.py and tests/test_two_way.py, tests/test_block.py. A random arrangement of
more than 20 000 particles runs with 2000 of them (the scale scene's own size is run by
scripts/bench_coupling.py --scale).
"""

import json

import pytest

from fesed.parallel import load_case_collective
from fesed.runs.case import run_case

from tests.conftest import CASES, particle_file_case


@pytest.mark.parametrize("path", sorted(CASES.glob("*.toml")), ids=lambda p: p.stem)
def test_case_runs_with_a_step_limit(comm, shared_tmp, stand_in_bed, path):
    out = str(shared_tmp(path.stem))
    base = (f"particles.arrangement.path='{stand_in_bed}'",) if particle_file_case(path) else ()   # another run's bed
    case = load_case_collective(path, base, comm)
    two_way = case.has("two_way")
    if getattr(case.particles.arrangement, "count", 0) > 20000:
        base = (*base, "particles.arrangement.count=2000")
    if two_way and case.numerics.method == "dem-cfd" and min(case.domain.size) >= 2e-3:   # narrow: as it is
        h = 2e-3 if max(case.domain.size) > 2e-2 else 1e-3
        case = load_case_collective(path, (*base, f"numerics.cell_size={h}", f"numerics.kernel_width={2 * h}"), comm)
    steps = 2 if two_way else 20
    summary = run_case(case, comm, out=out, max_steps=steps, log=lambda *a, **k: None)
    dem_steps = steps * summary["diagnostics"]["dem_substeps"] if two_way else steps
    assert summary["diagnostics"]["steps"] == dem_steps
    assert summary["counters"]["fluid_solves"] == (steps if two_way else 0)
    assert summary["effects"] == list(case.effect_names)
    comm.Barrier()
    if comm.Get_rank() == 0:
        assert json.load(open(f"{out}/summary.json"))["counters"]["dem_steps"] == dem_steps
