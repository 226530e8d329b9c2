"""The mean pressure gradient of a column periodic in z."""

import numpy as np


def mean_pressure_gradient(fluid_mass, solid_mass, acted_volume, g):
    r"""G [Pa/m] that carries the weight of fluid and particles in a column periodic in z,
    where no wall does: :math:`G\,V_{acted} = (M_f + M_s)\,g`.

    ``fluid_mass``, ``solid_mass`` [kg]; ``acted_volume`` [m^3]: the volume G acts on (the
    fluid's, or the whole box for VANS model B, plus the particles' when they feel the
    pressure gradient); ``g``: gravity vector [m/s^2]. Both methods use it: the FEM fluid feels
    -eps G (model A) or -G (model B), the SPH fluid's body acceleration is g - G / rho_f, and
    each particle with the ``pressure_gradient`` effect feels -V G, so the mixture's momentum
    stays zero."""
    return (fluid_mass + solid_mass) * np.asarray(g, dtype=float) / acted_volume
