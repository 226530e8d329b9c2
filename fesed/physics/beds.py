r"""Beds of spheres with fluid flowing through them: pressure drop and fluidisation.

A bed of porosity :math:`\varepsilon` and height L, spheres of diameter d, fluid of density
:math:`\rho` and viscosity :math:`\mu`, superficial velocity U (the flow rate over the whole
cross-section).
"""

import math

from fesed.physics import drag


def ergun_coefficients(eps, diameter, density, viscosity):
    """(a, b) of Ergun (1952), :math:`\\Delta P/L = aU + bU^2`: :math:`a = 150\\mu(1-\\varepsilon)^2
    /(\\varepsilon^3d^2)` [Pa s/m^2], :math:`b = 1.75\\rho(1-\\varepsilon)/(\\varepsilon^3 d)` [Pa s^2/m^3]."""
    phi = 1.0 - eps
    return 150.0 * viscosity * phi**2 / (eps**3 * diameter**2), 1.75 * density * phi / (eps**3 * diameter)


def ergun_pressure_gradient(superficial, eps, diameter, density, viscosity):
    """Ergun's :math:`\\Delta P/L = aU + bU^2` [Pa/m] (:func:`ergun_coefficients`)."""
    a, b = ergun_coefficients(eps, diameter, density, viscosity)
    return a * superficial + b * superficial**2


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


def bed_height_and_porosity(z, radius, area, top_share=0.01):
    """(height H [m], mean porosity 1 - sum V/(A H)) of a bed resting on z = 0: H is the height
    below which all but the top ``top_share`` of the particle centres lie, plus a radius (the
    few particles thrown above a fluidised bed's surface do not count)."""
    import numpy as np

    z, radius = np.asarray(z, float), np.asarray(radius, float)
    if len(z) == 0:
        return 0.0, 1.0
    height = float(np.quantile(z, 1.0 - top_share)) + float(np.mean(radius))
    solid = float(np.sum(4.0 / 3.0 * math.pi * radius**3))
    return height, 1.0 - solid / (area * height)


def minimum_fluidisation_velocity(eps, diameter, particle_density, density, viscosity, g):
    """U_mf [m/s]: the superficial velocity at which the Ergun pressure drop of a bed of porosity
    ``eps`` equals its buoyant weight, (rho_p - rho)(1 - eps) g per metre of bed."""
    a, b = ergun_coefficients(eps, diameter, density, viscosity)
    w = (particle_density - density) * (1.0 - eps) * g
    return 2.0 * w / (a + math.sqrt(a * a + 4.0 * b * w))


def richardson_zaki_exponent(reynolds, correlation="richardson_zaki"):
    """Exponent n of U = v_t eps^n at the terminal Reynolds number Re_t (d/D -> 0).

    ``"richardson_zaki"`` (1954): 4.65 (Re < 0.2), 4.4 Re^-0.03 (0.2-1), 4.4 Re^-0.1 (1-200),
    4.45 Re^-0.1 (200-500), 2.4 (> 500); it jumps by up to 6 % between the ranges.
    ``"garside"``: Garside & Al-Dibouni (1977), (5.1 + 0.28 Re^0.9)/(1 + 0.1 Re^0.9), 5.1 at
    Re -> 0 and 2.8 at Re -> inf."""
    if correlation == "garside":
        r = reynolds**0.9
        return (5.1 + 0.28 * r) / (1.0 + 0.1 * r)
    if correlation != "richardson_zaki":
        raise ValueError(f"correlation = {correlation!r}; allowed: 'richardson_zaki', 'garside'")
    if reynolds < 0.2:
        return 4.65
    if reynolds < 1.0:
        return 4.4 * reynolds**-0.03
    if reynolds < 200.0:
        return 4.4 * reynolds**-0.1
    if reynolds < 500.0:
        return 4.45 * reynolds**-0.1
    return 2.4
