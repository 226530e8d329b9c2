"""Every case file in cases/ loads and runs a few steps (smoke test with a step limit)."""

import json

import pytest

from fesed.parallel import load_case_collective
from fesed.run import run_case

from tests.conftest import CASES


@pytest.mark.parametrize("path", sorted(CASES.glob("*.toml")), ids=lambda p: p.stem)
def test_case_runs_with_a_step_limit(comm, tmp_path_factory, path):
    out = comm.bcast(str(tmp_path_factory.mktemp(path.stem)) if comm.Get_rank() == 0 else None)
    case = load_case_collective(path, (), comm)
    summary = run_case(case, comm, out=out, max_steps=20, log=lambda *a, **k: None)
    assert summary["diagnostics"]["steps"] == 20
    assert summary["effects"] == list(case.effect_names)
    comm.Barrier()
    if comm.Get_rank() == 0:
        assert json.load(open(f"{out}/summary.json"))["counters"]["dem_steps"] == 20
