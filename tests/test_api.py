"""The Python API (fesed/api.py) and the scripts of examples/ on 2 ranks."""

import re
import subprocess

import numpy as np
import pytest

import fesed
from fesed.config import CaseError
from tests.conftest import CASES, REPO
from tests.test_cli import PY, clean_env


def test_load_case_applies_dotted_and_double_underscore_overrides(comm):
    case = fesed.load_case(CASES / "sps_water.toml", comm, **{"numerics.cell_size": 1e-3}, effects__drag__law="di_felice")
    assert case.numerics.cell_size == 1e-3 and case.effect("drag").law == "di_felice"
    with pytest.raises(CaseError, match="numerics.cell_size"):
        fesed.load_case(CASES / "sps_water.toml", comm, numerics__cell_size=-1.0)


def test_run_returns_the_same_result_on_every_rank(comm, shared_tmp):
    case = fesed.load_case(CASES / "sps_water_glycerol.toml", comm, one_way=True, output__progress_interval=0)
    r = fesed.run(case, comm, out=shared_tmp("api"), log=lambda *a: None)
    assert r.error < 1e-4 and r.terminal_velocity == pytest.approx(r.reference_velocity, rel=1e-4)
    assert {"summary.json", "timeseries.csv", "particles.xdmf"} <= set(r.outputs)
    t, v = r.series["t [s]"], r.series["v_mean_z [m/s]"]
    assert len(t) == len(v) > 10 and t[0] == 0.0 and np.all(np.diff(t) > 0)
    assert abs(-v[-1] - r.diagnostics["final_velocity"]) <= 1e-15
    assert comm.allgather(r.terminal_velocity) == [r.terminal_velocity] * comm.Get_size()


def example(*args):
    p = subprocess.run(["mpirun", "-n", "2", PY, *map(str, args)], cwd=REPO, env=clean_env(),
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return p.stdout


def test_drag_law_example_meets_each_law(rank0_only):
    out = example("examples/drag_laws.py", "--one-way")
    found = re.findall(r"^(\w+) +terminal velocity (\S+) m/s  reference (\S+) m/s  error (\S+) %", out, re.M)
    assert [f[0] for f in found] == ["stokes", "schiller_naumann", "di_felice"]
    refs = [float(f[2]) for f in found]
    assert all(float(f[3]) < 0.01 for f in found) and max(refs) / min(refs) - 1 > 5e-3


def test_mesh_resolution_example_prints_its_rows(rank0_only):
    out = example("examples/mesh_resolution.py", "--cells", "1e-3", "--max-steps", "3")
    (row,) = re.findall(r"^h = (\S+) m  dofs +(\d+)  terminal velocity (\S+) m/s  error (\S+) %  wall (\S+) s", out, re.M)
    assert float(row[0]) == 1e-3 and int(row[1]) > 1000 and float(row[2]) > 0
