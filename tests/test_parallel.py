"""Collective input validation and the run on the test session's own ranks."""

import json

import pytest

from fesed.config import CaseError
from fesed.parallel import all_agree, load_case_collective
from fesed.runs.case import run_case

from tests.conftest import CASES
from tests.config.test_validation import BASE


def test_every_rank_refuses_a_case_one_rank_cannot_read(comm, rank_tmp):
    # rank 0 sees a valid file, the others a bad one: all must raise the same error
    path = rank_tmp / "case.toml"
    text = BASE if comm.Get_rank() == 0 else BASE.replace("t_end = 0.01", "t_end = -1.0")
    path.write_text(text)
    with pytest.raises(CaseError) as info:
        load_case_collective(path, (), comm)
    messages = comm.allgather(str(info.value))
    if comm.Get_size() > 1:
        assert len(set(messages)) == 1 and "numerics.t_end = -1.0" in messages[0]


def test_bad_override_refused_on_all_ranks(comm):
    with pytest.raises(CaseError, match="KEY=VALUE"):
        load_case_collective(CASES / "sps_water.toml", ["oops"], comm)


def test_all_agree(comm):
    assert all_agree(True, comm)
    assert not all_agree(comm.Get_rank() != 0, comm)


def test_run_case_on_all_ranks(comm, shared_tmp):
    out = str(shared_tmp("run"))
    case = load_case_collective(CASES / "sps_water.toml", ["numerics.t_end=1e-3"], comm, one_way=True)
    summary = run_case(case, comm, out=out, log=lambda *a, **k: None)
    assert summary["ranks"] == comm.Get_size()
    comm.Barrier()
    if comm.Get_rank() == 0:
        on_disk = json.loads(open(f"{out}/summary.json").read())
        assert on_disk["effects"] == summary["effects"] == ["gravity", "drag", "buoyancy"]
        assert on_disk["counters"]["fluid_solves"] == 0
