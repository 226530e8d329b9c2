"""Mutated case files on 2 ranks: every rank reaches the same verdict (so none waits
in a collective the others left), a refused case leaves no output, and an accepted one runs.

Hypothesis is derandomized so that both ranks draw the same mutants; each rank writes its own
copy of the file, as two processes reading one case would."""

import pathlib
import re

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mpi4py import MPI

from fesed.advisor import particle_count
from fesed.config import CaseError
from fesed.parallel import load_case_collective
from fesed.runs.case import run_case

from tests.config.test_fuzz import ORIGINALS, dumps, mutate

#: Accepted mutants are run for one step when they are this small (a mutant may legally ask
#: for a fine mesh that would take minutes to build).
RUN_LIMITS = {"particles": 2000, "cell_size": 4.9e-4}


def verdict(path, out, comm):
    try:
        case = load_case_collective(path, [], comm)
    except CaseError as err:
        return "refused", str(err)
    small = particle_count(case) <= RUN_LIMITS["particles"] and case.numerics.cell_size >= RUN_LIMITS["cell_size"]
    try:
        if small:
            run_case(case, comm, out=out, max_steps=1, log=lambda *a, **k: None)
            return "ran", ""
        from fesed.advisor import check

        check(case)
        return "accepted", ""
    except CaseError as err:
        return "advisor", str(err)


@settings(max_examples=60, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_mutants_end_alike_on_every_rank(data, shared_tmp):
    comm = MPI.COMM_WORLD
    name = data.draw(st.sampled_from(sorted(ORIGINALS)))
    text = dumps(mutate(ORIGINALS[name], data))
    base = pathlib.Path(str(shared_tmp("mutant")))
    path = base / f"rank{comm.Get_rank()}_{name}"
    path.write_text(text)
    out = base / "out"
    outcome = verdict(path, out, comm)
    # each rank read its own copy: the file's name in a message is the one thing allowed to differ
    outcomes = comm.allgather((outcome[0], re.sub(r"rank\d+_", "rank*_", outcome[1])))
    assert all(o == outcomes[0] for o in outcomes), outcomes
    if outcome[0] in ("refused", "advisor"):
        assert "Traceback" not in outcome[1] and outcome[1].strip()
        assert not out.exists(), "a refused case wrote output"
    if outcome[0] == "ran":
        assert (out / "summary.json").exists()
