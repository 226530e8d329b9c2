r"""The Wendland C2 smoothing kernel of SPH in three dimensions (Wendland 1995; Dehnen &
Aly 2012), support radius 2h:

.. math:: W(r, h) = \frac{21}{16\pi h^3}\,(1 - q/2)^4\,(2q + 1), \qquad q = r/h \in [0, 2],

normalised so that :math:`\int W\,dV = 1`. Its radial derivative and its derivative with
respect to the smoothing length (for the variable-h correction :math:`\Omega`, seed eq 6):

.. math::
    \frac{\partial W}{\partial r} = -\frac{21}{16\pi h^4}\,5q\,(1 - q/2)^3, \qquad
    \frac{\partial W}{\partial h} = -\frac{21}{16\pi h^4}\,\big[3(1 - q/2)^4(2q + 1) - 5q^2(1 - q/2)^3\big].

Units: W [1/m^3], dW/dr and dW/dh [1/m^4].
"""

import math

import numba

#: 21 / (16 pi): the 3D normalisation of the Wendland C2 kernel with support 2h.
SIGMA = 21.0 / (16.0 * math.pi)
#: Support radius in units of h.
SUPPORT = 2.0


@numba.njit(cache=True)
def w(r, h):
    """W(r, h) [1/m^3]."""
    q = r / h
    if q >= 2.0:
        return 0.0
    a = 1.0 - 0.5 * q
    return SIGMA / (h * h * h) * a * a * a * a * (2.0 * q + 1.0)


@numba.njit(cache=True)
def dw_dr(r, h):
    """dW/dr [1/m^4] (<= 0)."""
    return r * grad_factor(r, 1.0 / h)


@numba.njit(cache=True)
def dw_dh(r, h):
    """dW/dh [1/m^4]."""
    return dw_dh_inv(r, 1.0 / h)


@numba.njit(cache=True)
def grad_factor(r, inv_h):
    """(dW/dr) / r [1/m^5] from 1/h: :math:`-\\frac{105}{16\\pi} h^{-5} (1 - q/2)^3`, so that
    :math:`\\nabla_a W_{ab} = x_{ab}\\,` grad_factor, with no division by r (the SPH sums' form)."""
    q = r * inv_h
    if q >= 2.0:
        return 0.0
    a = 1.0 - 0.5 * q
    ih2 = inv_h * inv_h
    return -5.0 * SIGMA * ih2 * ih2 * inv_h * a * a * a


@numba.njit(cache=True)
def dw_dh_inv(r, inv_h):
    """dW/dh [1/m^4] from 1/h."""
    q = r * inv_h
    if q >= 2.0:
        return 0.0
    a = 1.0 - 0.5 * q
    ih2 = inv_h * inv_h
    return -SIGMA * ih2 * ih2 * (3.0 * a * a * a * a * (2.0 * q + 1.0) - 5.0 * q * q * a * a * a)
