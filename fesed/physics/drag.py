r"""Fluid-particle drag laws, shared by DEM-CFD and SPH-DEM.

Convention (one for every law)
------------------------------
The drag force on a particle of diameter :math:`d` moving at :math:`v_p` through fluid of
velocity :math:`v_f`, density :math:`\rho_f`, viscosity :math:`\mu` and local porosity
:math:`\varepsilon` is

.. math::  F = \gamma\,(v_f - v_p), \qquad
           \gamma = 3\pi\mu d\,\varepsilon\,\hat F(Re, \varepsilon)   \quad [\mathrm{kg/s}]

with the superficial slip :math:`u_t = \varepsilon (v_p - v_f)` and
:math:`Re = \rho_f |u_t| d / \mu` (seed eq 11). :math:`\hat F` is the drag normalised by
Stokes' law on the superficial slip; written with a drag coefficient and a voidage function
(seed eq 10, :math:`F = -\tfrac18 C_d f(\varepsilon)\pi d^2\rho_f|u_t|u_t`) it is

.. math::  \hat F = C_d\, f(\varepsilon)\, Re / 24 .

:math:`\hat F` stays finite as :math:`Re \to 0`, so :math:`\gamma` is well defined for a
particle at rest, which the semi-implicit drag update needs. The momentum-exchange
coefficient of seed eqs 3 and 17 (force per unit volume :math:`\beta (u - v_p)`, per
particle :math:`\beta V/(1-\varepsilon)\,(u - v_p)`) is :math:`\beta = \gamma (1-\varepsilon)/V`
(:func:`momentum_exchange_coefficient`).

Each law is a scalar Numba kernel ``F_hat(re, eps)``; :func:`make_drag_coefficient` builds a
compiled loop over particles for one law.
"""

import dataclasses
import math

import numba
import numpy as np

_jit = numba.njit(cache=True, fastmath=False)

#: Reynolds number below which Re-singular correlations are evaluated at this floor.
RE_FLOOR = 1.0e-6


@_jit
def stokes(re, eps):
    """Stokes drag, :math:`C_d = 24/Re`, no voidage function: :math:`\\hat F = 1`.

    Creeping flow past an isolated sphere (Stokes 1851); valid for Re < ~0.5. This is the
    seed's SPH-DEM "Stokes drag" (no Re correction at any Re).
    """
    return 1.0


@_jit
def clift(re, eps):
    """Seed eq 12 exactly as printed (Clift, Grace & Weber 1978), no voidage function.

    :math:`C_d = 24/Re` for Re < 0.5; :math:`C_d = 24/Re\\,(1 + 0.15 Re^{0.687})` for
    0.5 <= Re < 1000; :math:`C_d = 0.44` above (Newton regime, added so the law is total).
    Note the jump of 9.3 % at Re = 0.5 that eq 12 has; :func:`schiller_naumann` is the
    continuous form. The seed's DEM-CFD "Stokes drag".
    """
    if re < 0.5:
        return 1.0
    if re < 1000.0:
        return 1.0 + 0.15 * re**0.687
    return 0.44 * re / 24.0


@_jit
def schiller_naumann(re, eps):
    """Schiller & Naumann (1933), no voidage function.

    :math:`C_d = 24/Re\\,(1 + 0.15 Re^{0.687})` for Re < 1000, :math:`C_d = 0.44` above.
    Isolated sphere, valid for Re < 2e5 (Clift et al. 1978, Table 5.2).
    """
    if re < 1000.0:
        return 1.0 + 0.15 * re**0.687
    return 0.44 * re / 24.0


@_jit
def _di_felice_exponent(re):
    if re <= 0.0:
        return 3.7
    lg = 1.5 - math.log10(re)
    return 3.7 - 0.65 * math.exp(-0.5 * lg * lg)


@_jit
def di_felice(re, eps):
    """Di Felice (1994) with its voidage function (seed eqs 13-15).

    :math:`C_d = (0.63 + 4.8/\\sqrt{Re})^2` (Dallavalle), :math:`f = \\varepsilon^{-\\xi}`,
    :math:`\\xi = 3.7 - 0.65\\exp[-(1.5 - \\log_{10} Re)^2/2]`. Hence
    :math:`\\hat F = (0.63\\sqrt{Re} + 4.8)^2/24\\;\\varepsilon^{-\\xi}`, which tends to 0.96
    (not 1) as Re -> 0. Fitted for 1e-2 < Re < 1e4, 0.4 < eps <= 1.
    """
    return dallavalle(re, eps) * eps ** (-_di_felice_exponent(re))


@_jit
def coulson_richardson(re, eps):
    """Coulson & Richardson drag (seed eq 16), no voidage function.

    Seed eq 16 gives the force :math:`F = \\tfrac{\\pi}{4} d^2 \\rho_f |u_t| u_t X`,
    :math:`X = (1.8 Re^{-0.31} + 0.293 Re^{-0.06})^{3.45}` (X is R'/(rho u^2), the force per
    projected area over rho u^2, so :math:`C_d = 2X`), hence :math:`\\hat F = Re X / 12`.
    Intended for 1e-1 < Re < 1e3 (it tends to Stokes within 4 % at Re = 1e-2). It is weakly
    singular, :math:`\\hat F \\sim Re^{-0.07}`, as Re -> 0, so it is evaluated at
    Re >= RE_FLOOR (1e-6), which changes the force by less than its own fitting error.
    """
    r = max(re, 1.0e-6)
    x = (1.8 * r ** (-0.31) + 0.293 * r ** (-0.06)) ** 3.45
    return r * x / 12.0


@_jit
def wen_yu(re, eps):
    """Wen & Yu (1966): Schiller-Naumann with :math:`f = \\varepsilon^{-3.65}`.

    In Gidaspow's form :math:`\\beta = \\tfrac34 C_d \\varepsilon (1-\\varepsilon)\\rho_f
    |v_f - v_p| d^{-1} \\varepsilon^{-2.65}` with :math:`C_d = 24/Re(1 + 0.15 Re^{0.687})`
    (0.44 for Re >= 1000), Re on the superficial slip. Dilute to moderately dense
    suspensions, eps > ~0.8.
    """
    return schiller_naumann(re, eps) * eps ** (-3.65)


@_jit
def ergun(re, eps):
    """Ergun (1952) packed-bed pressure drop as a drag law.

    :math:`\\beta = 150\\,\\phi^2\\mu/(\\varepsilon d^2) + 1.75\\,\\phi\\,\\rho_f|v_f-v_p|/d`,
    :math:`\\phi = 1-\\varepsilon`, hence
    :math:`\\hat F = 25\\phi/(3\\varepsilon^2) + 1.75\\,Re/(18\\varepsilon^2)`. Dense beds,
    eps < ~0.8.
    """
    phi = 1.0 - eps
    return 25.0 * phi / (3.0 * eps * eps) + 1.75 * re / (18.0 * eps * eps)


@_jit
def gidaspow(re, eps):
    """Gidaspow (1994): Ergun for eps < 0.8, Wen & Yu for eps >= 0.8.

    The standard two-branch law of two-fluid and CFD-DEM codes; it jumps at eps = 0.8.
    """
    if eps < 0.8:
        return ergun(re, eps)
    return wen_yu(re, eps)


@_jit
def beetstra(re, eps):
    """Beetstra, van der Hoef & Kuipers (2007), AIChE J. 53, 489, eq 9 (monodisperse).

    With :math:`\\phi = 1-\\varepsilon` and Re on the superficial slip,

    .. math:: \\hat F = \\frac{10\\phi}{\\varepsilon^2} + \\varepsilon^2(1 + 1.5\\sqrt\\phi)
              + \\frac{0.413\\,Re}{24\\varepsilon^2}\\,
                \\frac{\\varepsilon^{-1} + 3\\phi\\varepsilon + 8.4 Re^{-0.343}}
                     {1 + 10^{3\\phi} Re^{-(1+4\\phi)/2}}

    Fitted to lattice-Boltzmann data for 0.1 < phi < 0.6 (eps 0.4-0.9), Re < 1000; tends
    to Stokes as phi -> 0, Re -> 0. Written so that Re = 0 is exact (no 0 x inf).
    """
    phi = 1.0 - eps
    e2 = eps * eps
    low = 10.0 * phi / e2 + e2 * (1.0 + 1.5 * math.sqrt(phi))
    if re <= 0.0:
        return low
    a = 0.5 * (1.0 + 4.0 * phi)
    ra = re**a
    inertial = (re * (1.0 / eps + 3.0 * phi * eps) + 8.4 * re**0.657) * ra / (ra + 10.0 ** (3.0 * phi))
    return low + 0.413 / (24.0 * e2) * inertial


@_jit
def dallavalle(re, eps):
    """Dallavalle (1948) single-sphere drag, :math:`C_d = (0.63 + 4.8/\\sqrt{Re})^2`, no
    voidage function: :math:`\\hat F = (0.63\\sqrt{Re} + 4.8)^2/24` (0.96 as Re -> 0).

    The drag coefficient inside Di Felice's, Rong's and Syamlal & O'Brien's laws.
    """
    s = 0.63 * math.sqrt(re) + 4.8
    return s * s / 24.0


@_jit
def rong(re, eps):
    """Rong, Dong & Yu (2013), Chem. Eng. Sci. 99, 44: Di Felice's form with an exponent
    fitted to LBM data of random packings, 0.4 <= eps <= 0.9, 10 <= Re <= 1000.

    :math:`\\hat F = (0.63\\sqrt{Re} + 4.8)^2/24\\;\\varepsilon^{-\\chi}`,
    :math:`\\chi = 2.65(\\varepsilon + 1) - (5.3 - 3.5\\varepsilon)\\varepsilon^2
    \\exp[-(1.5 - \\log_{10} Re)^2/2]`, Re on the superficial slip. At Re -> 0 the
    exponential vanishes and :math:`\\chi \\to 2.65(\\varepsilon + 1)`.
    """
    chi = 2.65 * (eps + 1.0)
    if re > 0.0:
        lg = 1.5 - math.log10(re)
        chi -= (5.3 - 3.5 * eps) * eps * eps * math.exp(-0.5 * lg * lg)
    return dallavalle(re, eps) * eps ** (-chi)


@_jit
def koch_hill(re, eps):
    """Koch & Hill (2001), J. Fluid Mech. 448, 213, in the form of van der Hoef et al. (2005):
    :math:`\\beta = 18\\mu\\varepsilon^2\\phi/d^2\\,(F_0 + F_3 Re/2)`, :math:`\\phi = 1-\\varepsilon`,

    .. math:: F_0 = \\frac{1 + 3\\sqrt{\\phi/2} + \\tfrac{135}{64}\\phi\\ln\\phi + 16.14\\phi}
                          {1 + 0.681\\phi - 8.48\\phi^2 + 8.16\\phi^3} \\ (\\phi < 0.4), \\quad
              F_0 = \\frac{10\\phi}{\\varepsilon^3} \\ (\\phi \\ge 0.4), \\quad
              F_3 = 0.0673 + 0.212\\phi + \\frac{0.0232}{\\varepsilon^5},

    Re on the superficial slip and the diameter; hence :math:`\\hat F = \\varepsilon (F_0 + F_3 Re/2)`.
    Fitted to LBM data for Re < ~40; F_0 jumps by 1 % at phi = 0.4.
    """
    phi = 1.0 - eps
    if phi >= 0.4:
        f0 = 10.0 * phi / eps**3
    elif phi > 0.0:
        f0 = ((1.0 + 3.0 * math.sqrt(0.5 * phi) + 135.0 / 64.0 * phi * math.log(phi) + 16.14 * phi)
              / (1.0 + 0.681 * phi - 8.48 * phi * phi + 8.16 * phi**3))
    else:
        f0 = 1.0
    f3 = 0.0673 + 0.212 * phi + 0.0232 / eps**5
    return eps * (f0 + 0.5 * f3 * re)


@_jit
def syamlal_obrien(re, eps):
    """Syamlal & O'Brien (1988, as in MFiX): the single-sphere Dallavalle drag at the Reynolds
    number Re_i/V_r, with V_r the terminal velocity of the suspension over that of one sphere
    (from Richardson-Zaki data; C1 = 0.8, D1 = 2.65):

    .. math:: \\beta = \\frac{3\\mu\\varepsilon\\phi}{4 V_r d^2}\\,(0.63\\sqrt{Re_i/V_r} + 4.8)^2,\\quad
              V_r = \\tfrac12\\left[A - 0.06 Re_i + \\sqrt{(0.06 Re_i)^2 + 0.12 Re_i(2B - A) + A^2}\\right],

    :math:`A = \\varepsilon^{4.14}`, :math:`B = 0.8\\varepsilon^{1.28}` (eps <= 0.85) or
    :math:`\\varepsilon^{2.65}`, with Re_i = Re/eps on the interstitial slip. Hence
    :math:`\\hat F = (0.63\\sqrt{Re_i/V_r} + 4.8)^2/(24 V_r)`; Dallavalle at eps = 1.
    """
    rei = re / eps
    a = eps**4.14
    b = 0.8 * eps**1.28 if eps <= 0.85 else eps**2.65
    vr = 0.5 * (a - 0.06 * rei + math.sqrt(0.0036 * rei * rei + 0.12 * rei * (2.0 * b - a) + a * a))
    s = 0.63 * math.sqrt(rei / vr) + 4.8
    return s * s / (24.0 * vr)


@dataclasses.dataclass(frozen=True)
class DragLaw:
    """A registered drag law: its normalised-drag kernel and where it may be trusted."""

    name: str
    normalised: object  # numba dispatcher F_hat(re, eps)
    title: str
    validity: str
    uses_porosity: bool

    def __call__(self, re, eps=1.0):
        return self.normalised(float(re), float(eps))


DRAG_LAWS = {
    law.name: law
    for law in (
        DragLaw("stokes", stokes, "Stokes, Cd = 24/Re", "Re < 0.5, isolated sphere", False),
        DragLaw("clift", clift, "seed eq 12 (Clift et al. 1978), Stokes below Re = 0.5",
                "Re < 1000, isolated sphere", False),
        DragLaw("schiller_naumann", schiller_naumann, "Schiller & Naumann 1933",
                "Re < 2e5, isolated sphere", False),
        DragLaw("di_felice", di_felice, "Di Felice 1994, seed eqs 13-15",
                "1e-2 < Re < 1e4, 0.4 < eps <= 1", True),
        DragLaw("coulson_richardson", coulson_richardson, "Coulson & Richardson, seed eq 16",
                "0.1 < Re < 1e3, isolated sphere", False),
        DragLaw("wen_yu", wen_yu, "Wen & Yu 1966", "eps > 0.8, Re < 1000", True),
        DragLaw("ergun", ergun, "Ergun 1952", "eps < 0.8 (packed beds)", True),
        DragLaw("gidaspow", gidaspow, "Gidaspow 1994: Ergun below eps 0.8, Wen & Yu above",
                "0.4 < eps <= 1", True),
        DragLaw("beetstra", beetstra, "Beetstra, van der Hoef & Kuipers 2007",
                "0.4 < eps < 0.9 (fitted), Re < 1000; Stokes limit at eps -> 1", True),
        DragLaw("dallavalle", dallavalle, "Dallavalle 1948, Cd = (0.63 + 4.8/sqrt(Re))^2",
                "Re < 1e4, isolated sphere", False),
        DragLaw("rong", rong, "Rong, Dong & Yu 2013: Di Felice's form, exponent fitted to packings",
                "0.4 < eps < 0.9, 10 < Re < 1000", True),
        DragLaw("koch_hill", koch_hill, "Koch & Hill 2001 (van der Hoef et al. 2005 form)",
                "0.4 < eps < 1, Re < ~40", True),
        DragLaw("syamlal_obrien", syamlal_obrien, "Syamlal & O'Brien 1988 (MFiX's C1 = 0.8, D1 = 2.65)",
                "fluidised beds, 0.4 < eps <= 1", True),
    )
}


def drag_law(name):
    """The registered law ``name``; a KeyError lists the valid names."""
    try:
        return DRAG_LAWS[name]
    except KeyError:
        raise KeyError(f"unknown drag law {name!r}; valid laws: {', '.join(DRAG_LAWS)}") from None


def reynolds(slip_speed, eps, diameter, density, viscosity):
    """Particle Reynolds number on the superficial slip, :math:`\\rho_f \\varepsilon |v_p - v_f| d/\\mu`."""
    return density * eps * slip_speed * diameter / viscosity


def drag_coefficient(law, slip_speed, eps, diameter, density, viscosity):
    """Scalar :math:`\\gamma` [kg/s] for one particle (convenience, not for hot loops)."""
    re = reynolds(slip_speed, eps, diameter, density, viscosity)
    return 3.0 * math.pi * viscosity * diameter * eps * law.normalised(re, eps)


def momentum_exchange_coefficient(gamma, eps, volume):
    """:math:`\\beta = \\gamma(1-\\varepsilon)/V` [kg/(m^3 s)] of seed eqs 3 and 17."""
    return gamma * (1.0 - eps) / volume


def make_drag_coefficient(law):
    """Compiled ``gamma = f(slip_speed[n], eps[n], diameter[n], density, viscosity, out[n])``.

    Fills ``out`` with :math:`\\gamma_i = 3\\pi\\mu d_i\\varepsilon_i\\hat F(Re_i, \\varepsilon_i)`
    for every particle; the law's kernel is captured at build time (no globals).
    """
    f_hat = law.normalised

    @numba.njit(cache=False)
    def fill(slip_speed, eps, diameter, density, viscosity, out):
        for i in range(slip_speed.shape[0]):
            re = density * eps[i] * slip_speed[i] * diameter[i] / viscosity
            out[i] = 3.0 * math.pi * viscosity * diameter[i] * eps[i] * f_hat(re, eps[i])
        return out

    return fill


def drag_coefficients(law, slip_speed, eps, diameter, density, viscosity):
    """Vectorised :math:`\\gamma` [kg/s] over particles (the fast path)."""
    slip_speed = np.ascontiguousarray(slip_speed, dtype=float)
    n = slip_speed.shape[0]
    eps = np.broadcast_to(np.asarray(eps, dtype=float), (n,)).copy()
    diameter = np.broadcast_to(np.asarray(diameter, dtype=float), (n,)).copy()
    return _fill_cache(law)(slip_speed, eps, diameter, float(density), float(viscosity), np.empty(n))


_FILLERS = {}


def _fill_cache(law):
    if law.name not in _FILLERS:
        _FILLERS[law.name] = make_drag_coefficient(law)
    return _FILLERS[law.name]
