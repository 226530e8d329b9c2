"""The hard-case suite (fesed/stability.py) on 2 ranks: each scene runs through ``run_case``
as a user would run it, and what it wrote must be finite, bounded by the physics, conserve
what the method conserves, and show no disturbance that grows; the cases marked
``compare_ranks`` must also give the same run on 1 rank. The 10^4-particle bed and the long
SPH run are marked slow (``scripts/test.sh --slow``)."""

import csv

import numpy as np
import pytest
from mpi4py import MPI

from fesed.parallel import load_case_collective
from fesed.run import run_case
from fesed.stability import GROWTH_LIMIT, HARD_CASES, OSCILLATION_LIMIT, hard_case, measure

from tests.conftest import CASES

#: The discrete continuity residual, relative to its terms: the Krylov solve stops at rtol
#: 1e-8 of the whole residual, of which continuity is a small part.
CONTINUITY_LIMIT = 1e-4

PARAMS = [pytest.param(c, id=c.name, marks=([pytest.mark.slow] if c.slow else [])
                        + ([pytest.mark.xfail(reason=c.known_failure, strict=True)] if c.known_failure else []))
          for c in HARD_CASES]


def run_hard(comm, tmp_path_factory, hc, extra=(), tag=""):
    world = MPI.COMM_WORLD
    out = world.bcast(str(tmp_path_factory.mktemp(hc.name + tag)) if world.Get_rank() == 0 else None)
    if comm.Get_size() < world.Get_size():
        out = f"{out}/rank{world.Get_rank()}"
    case = load_case_collective(CASES / hc.case, [*hc.overrides, *extra], comm)
    summary = run_case(case, comm, out=out, log=lambda *a, **k: None)
    comm.Barrier()
    m = measure(summary, out, case) if comm.Get_rank() == 0 else None
    return comm.bcast(m, root=0), summary, out


@pytest.mark.parametrize("hc", PARAMS)
def test_hard_case_stays_stable(comm, tmp_path_factory, hc):
    m, summary, _ = run_hard(comm, tmp_path_factory, hc)
    if comm.Get_rank() == 0:
        print(f"\n[hard case] {hc.name}: {m}")
    assert m["finite"], m
    assert m["max_speed"] <= m["speed_bound"], m
    assert m["kinetic_energy_max"] <= m["kinetic_energy_bound"] * (1 + 1e-12), m
    if "particles" in m:
        assert m["particles"][0] == m["particles"][1] == summary["diagnostics"]["particles"]
    if "solid_volume_error_max" in m and not m.get("porosity_floored_nodes"):
        assert m["solid_volume_error_max"] <= 1e-10, m
    if "continuity_residual_max" in m:
        assert m["continuity_residual_max"] <= CONTINUITY_LIMIT, m
    if "momentum_exchange_imbalance" in m:
        assert m["momentum_exchange_imbalance"] <= 1e-10, m
    for key in ("pressure_growth", "density_growth"):
        if m.get(key) is not None:
            assert m[key] <= GROWTH_LIMIT, (key, m)
    for key in ("pressure_oscillation", "density_oscillation"):
        if m.get(key) is not None:
            assert m[key] <= OSCILLATION_LIMIT, (key, m)
    if "momentum_decay_error" in m:
        assert m["momentum_decay_error"] <= 1e-10, m
        assert m["kinetic_energy_ratio_end"] < 1.0


def _series(out):
    rows = list(csv.DictReader(open(f"{out}/timeseries.csv")))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


@pytest.mark.parametrize("name", [c.name for c in HARD_CASES if c.compare_ranks])
def test_hard_case_two_ranks_equal_one(comm, tmp_path_factory, name):
    hc = hard_case(name)
    _, _, two = run_hard(comm, tmp_path_factory, hc, hc.rank_sets, tag="_2")
    _, _, one = run_hard(MPI.COMM_SELF, tmp_path_factory, hc, hc.rank_sets, tag="_1")
    a, b = _series(two), _series(one)
    assert np.array_equal(a["t [s]"], b["t [s]"])
    # 1e-15 m/s: a floor for a mean velocity that is zero up to round-off (the granular gas)
    for key, floor in (("v_mean_z [m/s]", 1e-15), ("kinetic_energy [J]", 0.0)):
        scale = np.abs(b[key]).max()
        assert np.abs(a[key] - b[key]).max() <= 1e-9 * scale + floor, key
