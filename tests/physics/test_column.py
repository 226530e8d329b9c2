"""The periodic column's mean pressure gradient (fesed/physics/column.py): with no wall to
carry it, G over the volume it acts on must carry the whole weight, so the mixture's momentum
stays zero."""

import numpy as np
import pytest

from fesed.parallel import load_case_collective
from fesed.physics.column import mean_pressure_gradient
from fesed.runs.dem_cfd import column_gradient
from tests.conftest import CASES


def test_gradient_over_the_acted_volume_is_the_total_weight():
    g = np.array([0.0, 0.0, -9.81])
    G = mean_pressure_gradient(2.0e-6, 5.0e-7, 1.5e-9, g)
    assert np.allclose(G * 1.5e-9, (2.0e-6 + 5.0e-7) * g, rtol=1e-15, atol=0)


@pytest.mark.parametrize("model, pressure", [("A", True), ("A", False), ("B", True)])
def test_dem_cfd_column_balances_fluid_and_particle_weight(comm, model, pressure):
    sets = ["numerics.method=dem-cfd", f"numerics.fluid_model={model}"]
    if not pressure:
        sets.append("effects.pressure_gradient=false")
    case = load_case_collective(CASES / "sps_air_two_way.toml", sets, comm)
    box, solid = float(np.prod(case.domain.size)), 4.0e-12
    G = column_gradient(case, solid)
    fluid_volume = box - solid if model == "A" else box           # model A: -eps G, model B: -G
    on_fluid = -G * fluid_volume
    on_particles = -G * solid if pressure else 0.0
    weight = (case.fluid.density * (box - solid) + case.particles.density * solid) * np.array([0, 0, -9.81])
    assert np.abs(on_fluid + on_particles + weight).max() <= 1e-14 * np.abs(weight).max()
