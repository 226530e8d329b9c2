"""A suspension settling into a sediment: the Kynch picture's interface and bed surface read off
particle heights, the sediment report against its inputs, and (slow) cases/sediment_bed.toml run
to rest."""

import math

import numpy as np
import pytest

from fesed.config import parse_case
from fesed.parallel import load_case_collective
from fesed.runs.case import run_case
from fesed.verification.suspensions import SuspensionSamples, interface_and_bed_surface, sediment_report

from tests.conftest import CASES

D, SIZE = 1.0e-4, (1.0e-3, 1.0e-3, 4.0e-3)
VOLUME = math.pi / 6 * D**3


def layered(bed, top, phi_bed=0.58, phi=0.2, seed=0):
    """Particle heights: a bed at solid fraction phi_bed from 0 to ``bed``, a suspension at ``phi``
    from ``bed`` to ``top`` [m] (uniformly at random within each)."""
    rng = np.random.default_rng(seed)
    area = SIZE[0] * SIZE[1]
    n_bed, n_susp = (int(round(f * area * h / VOLUME)) for f, h in ((phi_bed, bed), (phi, top - bed)))
    lower = rng.uniform(0.5 * D, bed - 0.5 * D, n_bed) if n_bed else np.zeros(0)
    return np.concatenate([lower, rng.uniform(bed, top - 0.5 * D, n_susp)])


@pytest.mark.parametrize("bed, top", [(0.0, 3.9e-3), (1.0e-3, 3.0e-3), (1.4e-3, 2.2e-3)])
def test_interface_and_bed_surface_of_a_layered_column(bed, top):
    """The interface within a diameter of the suspension's top and the bed surface within one
    2 d bin of the sediment's (the bins are 2 d; the top the 99.5 % quantile plus a radius)."""
    z = layered(bed, top)
    got_top, got_bed = interface_and_bed_surface(z, D, SIZE, 0.2)
    assert abs(got_top - top) < D
    assert abs(got_bed - bed) <= 2 * D + 1e-12


def test_sediment_report_reads_a_kynch_history():
    """Samples of an interface falling at U = 2.8 mm/s onto a bed rising to 1.33 mm: the fitted
    speed is U to round-off, the kinetic energy ratio the last sample's over the peak, and the
    contact load (N m g - F) / (N V (rho_p - rho_f) g) = 1 where the fluid carries buoyancy only."""
    case = parse_case((CASES / "sediment_bed.toml").read_text(), file="sediment_bed.toml")
    f, g = case.fluid, 9.81
    n = 1528
    t = np.linspace(0.0, 1.5, 241)
    U, final = 2.8e-3, 1.33e-3
    top = np.maximum(3.95e-3 - U * t, final)
    bed = np.minimum(final, 1.5e-3 * t)
    speed2 = np.where(t < 1.0, 1.0, 1e-9)
    buoyancy = n * VOLUME * f.density * g
    rows = np.stack([t, -U * np.ones_like(t), np.zeros_like(t), top, bed, speed2, np.full_like(t, buoyancy)], 1)
    hindered = {"richardson_zaki": 2.837e-3, "drag_law_mean_field": 2.957e-3}
    out = sediment_report(case, rows, n * VOLUME, hindered, rank=1)["sediment"]
    assert out["interface_speed"] == pytest.approx(U, rel=1e-9)
    assert out["error_richardson_zaki"] == pytest.approx(U / 2.837e-3 - 1, rel=1e-9)
    assert out["kinetic_energy_end_over_peak"] == pytest.approx(1e-9)
    assert out["contact_load_over_buoyant_weight"] == pytest.approx(1.0, rel=1e-12)
    assert out["bed_surface_end"] == final


def test_closed_column_samples_carry_the_kynch_columns():
    case = parse_case((CASES / "sediment_bed.toml").read_text(), file="sediment_bed.toml")
    samples = SuspensionSamples(case, 1528 * VOLUME)
    assert samples.columns[-2:] == ("interface_height [m]", "bed_surface_height [m]")
    z = layered(1.0e-3, 3.0e-3)
    row = samples.sample_particles(0.1, z, np.zeros((len(z), 3)), None, 0.0)
    assert len(row) == len(samples.columns) and samples.state().shape == (1, SuspensionSamples.WIDTH)


@pytest.mark.slow   # 1.5 s of a 1528-particle suspension settling: about 3 minutes on 2 ranks
def test_sediment_settles_to_rest_at_the_hindered_velocity(comm, shared_tmp):
    """cases/sediment_bed.toml: the interface falls at the Richardson-Zaki velocity at solid
    fraction 0.2 within 10 %, the sediment comes to rest (kinetic energy below 1e-6 of its peak)
    with no porosity floored, and its contacts carry the particles' buoyant weight within 2 %
    (at rest the fluid carries their buoyancy only: no pressure drop across a bed on a wall)."""
    out = run_case(load_case_collective(CASES / "sediment_bed.toml", ["output.xdmf=false", "output.progress_interval=0"],
                                        comm), comm, out=str(shared_tmp("sediment")), log=lambda *a, **k: None)
    d = out["diagnostics"]
    sediment = d["sediment"]
    assert d["particles"] == 1528
    assert abs(sediment["error_richardson_zaki"]) < 0.10                # measured +3.2 %
    assert sediment["kinetic_energy_end_over_peak"] < 1e-6
    assert abs(sediment["contact_load_over_buoyant_weight"] - 1) < 0.02
    assert 0.35 < sediment["bed_porosity"] < 0.5
    assert d["porosity_floored_nodes"] == 0
    # relative to the largest fluid velocity, which falls 1e4-fold as the bed comes to rest (2.5e-6)
    assert d["continuity_residual_max"] < 1e-4
