"""The hard-case suite (fesed/verification/hard_cases.py) on 2 ranks: each scene runs through ``run_case``
as a user would run it, and what it wrote must be finite, bounded by the physics, conserve
what the method conserves, and show no disturbance that grows; the cases marked
``compare_ranks`` must also give the same run on 1 rank. The 10^4-particle bed and the
h = d case are marked slow (``bash scripts/test.sh -m slow``)."""

import csv
import math

import numpy as np
import pytest
from mpi4py import MPI

from fesed.advisor import block_coupling_multiplier
from fesed.config import CaseError
from fesed.parallel import load_case_collective
from fesed.runs.case import run_case
from fesed.verification.hard_cases import GROWTH_LIMIT, HARD_CASES, OSCILLATION_LIMIT, hard_case, measure

from tests.conftest import CASES

#: The discrete continuity residual, relative to its terms: the Krylov solve stops at rtol
#: 1e-10 of the whole residual (fesed/fem/vans.py ITERATIVE), of which continuity is a small part.
CONTINUITY_LIMIT = 1e-4

PARAMS = [pytest.param(c, id=c.name, marks=[pytest.mark.slow] if c.slow else []) for c in HARD_CASES]

#: name -> output folder of the 2-rank runs above, for a rank comparison with no sets of its own
_TWO_RANK_RUNS = {}


def run_hard(comm, tmp_path_factory, hc, extra=(), tag=""):
    world = MPI.COMM_WORLD
    out = world.bcast(str(tmp_path_factory.mktemp(hc.name + tag)) if world.Get_rank() == 0 else None)
    if comm.Get_size() < world.Get_size():
        out = f"{out}/rank{world.Get_rank()}"
    case = load_case_collective(CASES / hc.case, [*hc.overrides, *extra], comm)
    summary = run_case(case, comm, out=out, log=lambda *a, **k: None)
    comm.Barrier()
    m = measure(summary, out, case, hc.plateau, hc.plateau_of) if comm.Get_rank() == 0 else None
    return comm.bcast(m, root=0), summary, out


@pytest.mark.parametrize("hc", PARAMS)
def test_hard_case_stays_stable(comm, tmp_path_factory, hc):
    if hc.refused:                        # known to fail: the advisor stops it, on every rank, naming the remedy
        with pytest.raises(CaseError, match=hc.refused) as err:
            run_hard(comm, tmp_path_factory, hc)
        assert "->" in str(err.value)
        return
    m, summary, out = run_hard(comm, tmp_path_factory, hc)
    _TWO_RANK_RUNS[hc.name] = out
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
    if hc.terminal_error is not None:
        assert m["terminal_velocity_error"] <= hc.terminal_error, m
    if hc.drift is not None:
        assert m["plateau_drift"] <= hc.drift, m
    if "momentum_decay_error" in m:
        assert m["momentum_decay_error"] <= 1e-10, m
        assert m["kinetic_energy_ratio_end"] < 1.0


def _series(out):
    rows = list(csv.DictReader(open(f"{out}/timeseries.csv")))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


@pytest.mark.parametrize("name", [pytest.param(c.name, marks=[pytest.mark.slow] if c.slow or c.slow_ranks else [])
                                  for c in HARD_CASES if c.compare_ranks])
def test_hard_case_two_ranks_equal_one(comm, tmp_path_factory, name):
    hc = hard_case(name)
    two = None if hc.rank_sets else _TWO_RANK_RUNS.get(name)      # the same run, made by the test above
    if two is None:
        _, _, two = run_hard(comm, tmp_path_factory, hc, hc.rank_sets, tag="_2")
    _, _, one = run_hard(MPI.COMM_SELF, tmp_path_factory, hc, hc.rank_sets, tag="_1")
    a, b = _series(two), _series(one)
    assert np.array_equal(a["t [s]"], b["t [s]"])
    # 1e-15 m/s: a floor for a mean velocity that is zero up to round-off (the granular gas)
    for key, floor in (("v_mean_z [m/s]", 1e-15), ("kinetic_energy [J]", 0.0)):
        scale = np.abs(b[key]).max()
        assert np.abs(a[key] - b[key]).max() <= 1e-9 * scale + floor, key


@pytest.mark.slow   # the lagged coupling's model (numerics.counterflow = 'lagged'; not the default)
def test_block_coupling_multiplier_is_the_measured_one(comm, tmp_path_factory):
    """eps = 0.5 at dt = 1.2e-4 s: the advisor predicts lambda = -0.58 (a warning); the block's
    velocity series v_{n+1} - v_inf = lambda (v_n - v_inf), fitted over every fluid step, gives
    -0.64 (measured): within 0.1."""
    hc = hard_case("block_eps_050")
    sets = ("numerics.dt=1.2e-4", "numerics.dem_substeps=8", "numerics.t_end=3.6e-3", "output.sample_interval=1.2e-4",
            "numerics.counterflow='lagged'")
    _, summary, out = run_hard(comm, tmp_path_factory, hc, sets, tag="_lambda")
    finding = next(f for f in summary["advisor"] if f["quantity"] == "block_coupling_multiplier")
    assert finding["level"] == "warning" and -1.0 < finding["value"] < -0.5
    v = _series(out)["v_mean_z [m/s]"][2:]                 # after the first (start-up) steps
    slope, _ = np.polyfit(v[:-1], v[1:], 1)
    print(f"\n[hard case] lambda predicted {finding['value']:.3f}, fitted {slope:.3f}")
    assert abs(slope - finding["value"]) <= 0.1, (slope, finding["value"])


@pytest.mark.parametrize("steps", [pytest.param((1.56e-3,), id="tau_p"),
                                   pytest.param((1.56e-4, 1.56e-3), id="tau_p_10-tau_p", marks=pytest.mark.slow)])
def test_implicit_counterflow_settles_a_dense_block_at_any_fluid_step(comm, tmp_path_factory, steps):
    """eps = 0.5 in the 1 x 1 mm section (cell porosity), implicit counter-flow, fluid steps
    tau_p (the default run) and tau_p/10 (slow; the lagged coupling's lambda: -3.0 and -0.92,
    refused). At tau_p the block overshoots its plateau by under 3 % (measured 1.1 %) and is
    within 1e-4 of it after 6 steps (measured 6); at tau_p/10 the share of the pressure force
    that accelerates the counter-flow is still lagged, the block swings by about -0.67 per step
    from rest (overshoot 7.1 %, under 10 %) and is within 1e-4 after 25 steps (measured 21).
    The plateaus within 3 % of eq 20 (0.036 / 0.037 %) and of each other within 1e-4 (3e-6)."""
    plateau = {}
    for dt in steps:
        settled, overshoot = (25, 0.10) if dt < 1e-3 else (6, 0.03)
        hc = hard_case("block_eps_050_tau_p_10" if dt < 1e-3 else "block_eps_050_tau_p")
        _, summary, out = run_hard(comm, tmp_path_factory, hc, tag=f"_{dt:g}")
        v = -_series(out)["v_mean_z [m/s]"]
        error = v / v[-1] - 1.0
        assert error.max() < overshoot, error
        assert np.all(np.abs(error[settled:]) < 1e-4), (settled, error)
        plateau[dt] = summary["diagnostics"]["terminal_velocity"]
        assert summary["diagnostics"]["terminal_velocity_error"] < 0.03
    if len(plateau) == 2:
        assert abs(plateau[1.56e-3] / plateau[1.56e-4] - 1) < 1e-4


def test_block_coupling_multiplier_limits():
    """lambda = 1 at dt = 0 and -k(2 + k) for dt >> m/gamma, k = (1 - eps)/eps: a block is stable
    at every step iff k(2 + k) < 1, i.e. k < sqrt(2) - 1, eps > 1/sqrt(2) = 0.707."""
    assert block_coupling_multiplier(0.5, 0.0) == 1.0
    assert block_coupling_multiplier(0.5, 50.0) == pytest.approx(-3.0)
    k = np.sqrt(2.0) - 1.0
    assert block_coupling_multiplier(1.0 / (1.0 + k), 1e3) == pytest.approx(-1.0)
    for a in (0.1, 1.0, 10.0):                         # implicit: e^{-a (1 + k)^2}, monotone at every step
        assert block_coupling_multiplier(0.5, a, implicit=True) == pytest.approx(math.exp(-4 * a))
