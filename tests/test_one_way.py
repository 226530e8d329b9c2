"""One-way single-particle sedimentation in the seed's three fluids (the cases run with
--one-way: the fluid at rest, not solved)."""

import csv
import json

import numpy as np
import pytest

from fesed.parallel import load_case_collective
from fesed.physics.drag import DRAG_LAWS
from fesed.runs.case import run_case

from tests.conftest import CASES

FLUID_CASES = ["sps_water", "sps_air", "sps_water_glycerol"]


def run(comm, shared_tmp, name, sets=()):
    out = str(shared_tmp(name))
    case = load_case_collective(CASES / f"{name}.toml", ["output.xdmf=false", *sets], comm, one_way=True)
    summary = run_case(case, comm, out=out, log=lambda *a, **k: None)
    comm.Barrier()
    return summary, out


@pytest.mark.parametrize("name", FLUID_CASES)
def test_stokes_settling_follows_eq18_over_ten_relaxation_times(comm, shared_tmp, name):
    summary, out = run(comm, shared_tmp, name)
    d = summary["diagnostics"]
    tau = d["reference"]["relaxation_time"]
    assert d["simulated"] and summary["counters"]["fluid_solves"] == 0
    rows = list(csv.DictReader(open(f"{out}/timeseries.csv")))
    t = np.array([float(r["t [s]"]) for r in rows])
    err = np.array([float(r["relative_error [-]"]) for r in rows])
    assert t[-1] >= 10 * tau
    assert np.max(err[t > 0]) < 5e-3
    assert d["terminal_velocity_error"] < 5e-3 and d["on_plateau"]


@pytest.mark.parametrize("law", [law for law in DRAG_LAWS if law != "ergun"])
@pytest.mark.parametrize("name", FLUID_CASES)
def test_terminal_velocity_for_every_drag_law(comm, shared_tmp, name, law):
    """Ergun is left out: a packed-bed law has no Stokes limit for a lone particle (eps = 1)."""
    summary, out = run(comm, shared_tmp, name, [f"effects.drag.law='{law}'"])
    d = summary["diagnostics"]
    assert d["reference"]["drag_law"] == law
    assert d["terminal_velocity_error"] < 5e-3, (name, law, d["terminal_velocity_error"])


def test_summary_records_the_run(comm, shared_tmp):
    summary, out = run(comm, shared_tmp, "sps_water", ["numerics.t_end=1e-3"])
    if comm.Get_rank() == 0:
        on_disk = json.load(open(f"{out}/summary.json"))
        assert on_disk["effects"] == ["gravity", "drag", "buoyancy"]
        assert on_disk["diagnostics"]["steps"] == 65            # ceil(1e-3 / 1.56e-5)
        assert on_disk["ranks"] == comm.Get_size()
