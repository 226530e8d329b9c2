"""Errors a user meets end as one ``fesed:`` message on every rank, with no traceback and
nothing left waiting, and the output written before them stays readable (fesed/cli.py)."""

import csv
import subprocess
import time
import xml.etree.ElementTree as ET

from tests.conftest import CASES
from tests.test_cli import PY, clean_env, fesed

#: Both ranks must be gone this long after the run starts (set-up included; measured 3-5 s).
LIMIT_S = 30.0


def readable(out, fluid=False):
    """The CSV rows and the XDMF index written before the error parse; returns the row count."""
    with open(out / "timeseries.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0][0] == "t [s]" and len(rows) >= 2 and all(len(r) == len(rows[0]) for r in rows)
    for name in ("particles.xdmf",) + (("fluid.xdmf",) if fluid else ()):
        ET.parse(out / name)
    return len(rows) - 1


def fesed_messages(stderr):
    return [line for line in stderr.splitlines() if line.startswith("fesed:")]


def test_a_particle_leaving_a_closed_box_is_one_message(rank0_only, tmp_path):
    out = tmp_path / "lost"
    start = time.perf_counter()
    p = fesed("run", CASES / "sps_water.toml", "--one-way", "--out", out,
              "--set", "particles.arrangement.position=[2e-3, 2e-3, 1e-4]", ranks=2, timeout=LIMIT_S)
    assert time.perf_counter() - start < LIMIT_S
    assert p.returncode == 3 and "Traceback" not in p.stderr, p.stderr
    (message,) = fesed_messages(p.stderr)
    assert "left the box" in message and "z < 0 m" in message and "contacts" in message and "t = " in message
    assert readable(out) > 1


def test_a_diverging_solve_is_one_message(rank0_only, tmp_path):
    out = tmp_path / "diverged"
    p = fesed("run", CASES / "sps_water.toml", "--out", out, "--set", "numerics.cell_size=1e-3",
              "--set", "numerics.petsc={ksp_max_it='2'}", ranks=2, timeout=LIMIT_S)
    assert p.returncode == 3 and "Traceback" not in p.stderr, p.stderr
    (message,) = fesed_messages(p.stderr)
    assert "diverged" in message and "step 1 of" in message and "numerics.dt" in message
    assert readable(out, fluid=True) == 1                  # the initial sample


FAULT = """
import sys
from mpi4py import MPI
from fesed.dem.simulation import DEMSimulation
step = DEMSimulation.step
calls = []
def faulty(self, n=1):
    calls.append(n)
    if MPI.COMM_WORLD.Get_rank() == 1 and len(calls) > 3:
        raise RuntimeError("injected on rank 1")
    return step(self, n)
DEMSimulation.step = faulty
from fesed.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_an_exception_on_one_rank_stops_every_rank(rank0_only, tmp_path):
    out = tmp_path / "fault"
    cmd = ["mpirun", "-n", "2", PY, "-c", FAULT, "run", str(CASES / "sps_water.toml"), "--one-way", "--out", str(out)]
    start = time.perf_counter()
    p = subprocess.run(cmd, env=clean_env(), capture_output=True, text=True, timeout=LIMIT_S)
    assert time.perf_counter() - start < LIMIT_S
    assert p.returncode != 0 and "Traceback" not in p.stderr, p.stderr
    (message,) = fesed_messages(p.stderr)
    assert message.startswith("fesed: rank 1 of 2: RuntimeError: injected on rank 1")
    assert readable(out) >= 3
