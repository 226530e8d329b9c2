"""Observed order of convergence and Richardson extrapolation (Roache 1998, ch. 5).

For a quantity f computed at spacings h_1 > h_2 > h_3 with a constant ratio r = h_1/h_2 =
h_2/h_3 and f(h) = f_0 + C h^p + o(h^p):

    p = ln((f_1 - f_2) / (f_2 - f_3)) / ln r,     f_0 ~ f_3 + (f_3 - f_2) / (r^p - 1).

For errors e_k of a method of order p against an exact solution, the pairwise observed order
is ln(e_k / e_{k+1}) / ln(h_k / h_{k+1}).
"""

import math


def pairwise_orders(spacings, errors):
    """Observed orders between successive (spacing, error) pairs."""
    return [math.log(errors[i] / errors[i + 1]) / math.log(spacings[i] / spacings[i + 1])
            for i in range(len(errors) - 1)]


def observed_order(values, ratio):
    """Order p from three values on spacings refined by the constant ``ratio`` (> 1); None when
    the differences do not shrink monotonically (no asymptotic range)."""
    f1, f2, f3 = values
    d12, d23 = f1 - f2, f2 - f3
    if d12 == 0 or d23 == 0 or d12 / d23 <= 0:
        return None
    return math.log(d12 / d23) / math.log(ratio)


def richardson(values, ratio, order=None):
    """Extrapolated value from the finest two of ``values`` (coarse to fine) with ``order``
    (observed from the last three when None); returns (value, order) or (None, None)."""
    p = order if order is not None else observed_order(values[-3:], ratio)
    if p is None or p <= 0:
        return None, None
    f2, f3 = values[-2], values[-1]
    return f3 + (f3 - f2) / (ratio ** p - 1.0), p
