r"""Beds of spheres with fluid flowing through them: pressure drop and fluidisation.

A bed of porosity :math:`\varepsilon` and height L, spheres of diameter d, fluid of density
:math:`\rho` and viscosity :math:`\mu`, superficial velocity U (the flow rate over the whole
cross-section).
"""

import math

from fesed.physics import drag


def ergun_pressure_gradient(superficial, eps, diameter, density, viscosity):
    """Ergun (1952): :math:`\\Delta P/L = 150\\mu(1-\\varepsilon)^2U/(\\varepsilon^3d^2)
    + 1.75\\rho(1-\\varepsilon)U^2/(\\varepsilon^3 d)` [Pa/m]."""
    phi = 1.0 - eps
    return (150.0 * viscosity * phi**2 * superficial / (eps**3 * diameter**2)
            + 1.75 * density * phi * superficial**2 / (eps**3 * diameter))


def drag_law_pressure_gradient(law, superficial, eps, diameter, density, viscosity):
    """[Pa/m] of a fixed, uniform bed whose fluid-particle force is the drag law ``law``
    (fesed/physics/drag.py) alone: the fluid's momentum balance in model A,
    :math:`\\varepsilon\\,dp/dz = -n\\gamma u`, with the interstitial velocity
    :math:`u = U/\\varepsilon` (the particles' slip) and :math:`n = (1-\\varepsilon)/V` spheres per
    volume. For ``ergun`` this is :func:`ergun_pressure_gradient` exactly."""
    volume = math.pi / 6.0 * diameter**3
    slip = superficial / eps
    gamma = drag.drag_coefficient(drag.drag_law(law), slip, eps, diameter, density, viscosity)
    return (1.0 - eps) / volume * gamma * slip / eps


def buoyant_weight_per_area(eps, height, particle_density, fluid_density, g):
    """:math:`(\\rho_p - \\rho)(1-\\varepsilon) g L` [Pa]: the pressure drop a fluidised bed holds."""
    return (particle_density - fluid_density) * (1.0 - eps) * g * height
