"""Collective input validation and the run on the test session's own ranks."""

import json
import math

import numpy as np
import pytest
from mpi4py import MPI

from fesed.config import CaseError
from fesed.parallel import all_agree, exact_sums, load_case_collective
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


def test_exact_sums_do_not_depend_on_the_split(comm):
    """Values spread over 12 decades, split unevenly among the ranks: the sums are bitwise those
    of one rank holding all of them, and within count^2 2^-63 of the column's largest value of
    the correctly rounded sum (math.fsum); a column of zeros sums to 0."""
    rng = np.random.default_rng(7)
    values = rng.standard_normal(5000) * 10.0 ** rng.uniform(-12, 0, 5000)
    ones = np.ones(5000)
    cut = np.sort(rng.choice(np.arange(1, 5000), comm.Get_size() - 1, replace=False))
    part = np.split(np.arange(5000), cut)[comm.Get_rank()]
    here = exact_sums(comm, (values[part], ones[part], np.zeros(len(part))), 5000)
    alone = exact_sums(MPI.COMM_SELF, (values, ones, np.zeros(5000)), 5000)
    assert here == alone
    bound = 5000**2 * 2.0**-63 * np.abs(values).max()
    assert abs(here[0] - math.fsum(values)) <= bound and here[1] == 5000.0 and here[2] == 0.0
