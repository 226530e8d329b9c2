"""Implementations of the particle-force effects: gravity, buoyancy, drag.

Each is built from its effect parameters and the case, and acts on particle arrays
(masses [kg], volumes [m^3], diameters [m], velocities [m/s]). Gravity acts along -z.
"""

import numpy as np

from fesed.physics.drag import drag_coefficients, drag_law


class Gravity:
    """Weight :math:`m g` along -z [N]."""

    def __init__(self, params, case):
        self.g = params.g

    def force(self, mass, volume):
        f = np.zeros((mass.shape[0], 3))
        f[:, 2] = -mass * self.g
        return f


class Buoyancy:
    """Archimedes force :math:`\\rho_f V g` along +z [N] of a fluid at hydrostatic rest.

    In two-way coupled scenes buoyancy is carried by the pressure-gradient force instead.
    """

    def __init__(self, params, case):
        self.density = case.fluid.density
        self.g = case.effect("gravity").g

    def force(self, mass, volume):
        f = np.zeros((volume.shape[0], 3))
        f[:, 2] = self.density * volume * self.g
        return f


class Drag:
    """Drag :math:`\\gamma (v_f - v_p)` with :math:`\\gamma` from the case's law.

    :meth:`coefficient` returns :math:`\\gamma` [kg/s] per particle so that integrators can
    treat the linear part implicitly.
    """

    def __init__(self, params, case):
        self.law = drag_law(params.law)
        self.density = case.fluid.density
        self.viscosity = case.fluid.viscosity

    def coefficient(self, slip_speed, eps, diameter):
        return drag_coefficients(self.law, slip_speed, eps, diameter, self.density, self.viscosity)
