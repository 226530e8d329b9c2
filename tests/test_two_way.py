"""Two-way DEM-CFD single-particle sedimentation (fesed.runs.dem_cfd) on a coarse column.

The reference is seed eq 18. The tests run the seed's cases on the coarsest mesh
(h = 1 mm, 3.6k dofs, default kernel radius 2 h = 2 mm) so that they fit in the default suite;
the default resolution of the cases (h = 0.5 mm) is measured by scripts/bench_coupling.py.
"""

import csv

import numpy as np
import pytest
from mpi4py import MPI

from fesed.parallel import load_case_collective
from fesed.runs.case import run_case

from tests.conftest import CASES

COARSE = ["numerics.cell_size=1e-3", "output.xdmf=false", "output.progress_interval=0"]


def run(comm, tmp_path_factory, name, sets=(), one_way=False, tag=None, max_steps=None):
    world = MPI.COMM_WORLD
    out = world.bcast(str(tmp_path_factory.mktemp(tag or name)) if world.Get_rank() == 0 else None)
    if comm.Get_size() < world.Get_size():                # serial copies on every rank: own folders
        out = f"{out}/rank{world.Get_rank()}"
    case = load_case_collective(CASES / f"{name}.toml", [*COARSE, *sets], comm, one_way=one_way)
    summary = run_case(case, comm, out=out, max_steps=max_steps, log=lambda *a, **k: None)
    comm.Barrier()
    rows = list(csv.DictReader(open(f"{out}/timeseries.csv")))
    t = np.array([float(r["t [s]"]) for r in rows])
    v = -np.array([float(r["v_mean_z [m/s]"]) for r in rows])
    return summary, t, v


#: A tight Krylov tolerance, so that 1 and 2 ranks differ by round-off only (the default
#: rtol 1e-8 leaves partition-dependent differences of 5e-6 relative in v on this case).
EXACT = ["numerics.t_end=1.56e-3", "numerics.petsc={ksp_rtol='1e-13'}"]


@pytest.fixture(scope="module")
def glycerol(comm, tmp_path_factory):
    """100 fluid steps at the solver's default tolerance (the production setting)."""
    return run(comm, tmp_path_factory, "sps_water_glycerol", ["numerics.t_end=1.56e-3"])


def test_two_way_water_glycerol_terminal_velocity_within_one_percent_of_eq18(glycerol):
    summary, t, v = glycerol
    d = summary["diagnostics"]
    assert summary["counters"]["fluid_solves"] == 100 and d["method"] == "dem-cfd (two-way)"
    assert d["terminal_velocity_error"] <= 0.01, d["terminal_velocity_error"]
    assert d["momentum_exchange_imbalance"] <= 1e-10
    assert abs(d["solid_volume_on_mesh"] - np.pi / 6 * 1e-12) <= 1e-10 * np.pi / 6 * 1e-12
    # the disturbance the particle leaves in the fluid only ever speeds it up (it drags fluid along)
    ref = summary["diagnostics"]["reference"]["terminal_velocity"]
    assert np.all(v[1:] > 0) and v[-1] >= ref * (1 - np.exp(-t[-1] / d["reference"]["relaxation_time"])) * 0.999


def test_two_ranks_agree_with_one_rank(comm, tmp_path_factory):
    """The first 5 fluid steps (the acceleration, where v(t) changes fastest), 1 rank and 2."""
    if comm.Get_size() == 1:
        pytest.skip("needs 2 ranks")
    _, t1, v1 = run(MPI.COMM_SELF, tmp_path_factory, "sps_water_glycerol", EXACT, tag="alone", max_steps=5)
    _, t2, v2 = run(comm, tmp_path_factory, "sps_water_glycerol", EXACT, tag="together", max_steps=5)
    assert len(v1) == len(v2) >= 4 and np.allclose(t1, t2, rtol=0, atol=1e-15)
    assert np.abs(v1 - v2).max() <= 1e-6 * np.abs(v2).max()


def test_one_way_run_solves_no_fluid(comm, tmp_path_factory):
    summary, t, v = run(comm, tmp_path_factory, "sps_water_glycerol", ["numerics.t_end=1.56e-3"], one_way=True)
    assert summary["counters"]["fluid_solves"] == 0
    assert summary["diagnostics"]["method"].startswith("dem (one-way")
    assert "two_way" not in summary["effects"] and "buoyancy" in summary["effects"]


@pytest.mark.slow
def test_fluid_step_of_ten_relaxation_times_reaches_the_same_terminal_velocity(comm, tmp_path_factory):
    """Water, fluid step 10 tau_p (10 DEM sub-steps of tau_p) against tau_p / 5, both to 40 tau_p.
    Slow (23 s): the default suite runs the same step as the hard case fluid_step_10_tau_p
    (tests/stability), bounded at 1 % against eq 18 (measured 0.23 %)."""
    tau = 1.56e-3
    big, tb, vb = run(comm, tmp_path_factory, "sps_water", [f"numerics.t_end={40 * tau}", f"numerics.dt={10 * tau}",
                                                            f"output.sample_interval={10 * tau}"], tag="big")
    small, ts, vs = run(comm, tmp_path_factory, "sps_water", [f"numerics.t_end={40 * tau}", f"numerics.dt={tau / 5}",
                                                              f"output.sample_interval={10 * tau}"], tag="small")
    assert len(vb) == len(vs) == 5 and np.allclose(tb, ts)
    assert abs(vb[-1] - vs[-1]) <= 0.01 * vs[-1]
    assert np.all(np.diff(vb) >= 0)                      # no overshoot, no oscillation


def test_two_way_air_in_a_column_periodic_in_z_follows_eq18(comm, tmp_path_factory):
    """Air, two-way, the fluid periodic in z as well (the particle falls 60 columns in 13 tau_p):
    the mean pressure gradient carries the weight of air and particle, the solved fluid is the
    particle's disturbance. Over the first 0.4 tau_p (40 fluid steps) v(t) stays within 1 % of
    eq 18's transient (measured 0.2 %; 0.64 % slower than eq 18 at the end of the full run,
    tests marked slow), and the exchange balances."""
    from fesed.physics.settling import stokes_settling_velocity

    summary, t, v = run(comm, tmp_path_factory, "sps_air_two_way", ["numerics.method='dem-cfd'"], max_steps=40)
    d = summary["diagnostics"]
    assert d["method"] == "dem-cfd (two-way)" and summary["counters"]["fluid_solves"] == 40
    rho, mu = 1.1839, 1.86e-5                                   # seed Table 3, air
    weight = (1.1839 * (4e-3 * 4e-3 * 6e-3 - np.pi / 6e12) + 2500.0 * np.pi / 6e12) * 9.81
    assert d["mean_pressure_gradient"][2] == pytest.approx(-weight / (4e-3 * 4e-3 * 6e-3), rel=1e-12)
    ref = stokes_settling_velocity(t[1:], 1e-4, 2500.0, rho, mu)
    assert np.abs(v[1:] / ref - 1).max() <= 0.01
    assert d["momentum_exchange_imbalance"] <= 1e-10


@pytest.mark.slow
def test_two_way_air_terminal_velocity_within_three_percent_of_eq18(comm, tmp_path_factory):
    """The whole 0.6 s (8 tau_p, 804 fluid steps, about 100 s on 2 ranks): the 3 % target for air
    (measured 0.69 %, slower than eq 18: in a periodic column the air flows back up past the
    particle, 1.2 % of its speed here, which outweighs the kernel's own-disturbance bias)."""
    summary, _, _ = run(comm, tmp_path_factory, "sps_air_two_way", ["numerics.method='dem-cfd'"])
    assert summary["diagnostics"]["terminal_velocity_error"] <= 0.03
