"""The Pareto front of error against cost, and the cheapest setting that reaches an error.

Pure functions on sequences of (cost, error) pairs; a point is on the front when no other
point is at most as costly and at most as wrong, and strictly better in one of the two.
"""

import math


def pareto_front(costs, errors):
    """Indices of the non-dominated points, in order of rising cost."""
    pts = [(c, e, i) for i, (c, e) in enumerate(zip(costs, errors)) if _finite(c) and _finite(e)]
    pts.sort(key=lambda p: (p[0], p[1]))
    front, best = [], math.inf
    for c, e, i in pts:
        if e < best:
            front.append(i)
            best = e
    return front


def cheapest_reaching(costs, errors, target):
    """Index of the least costly point with error <= ``target``, or None."""
    ok = [(c, i) for i, (c, e) in enumerate(zip(costs, errors)) if _finite(c) and _finite(e) and e <= target]
    return min(ok)[1] if ok else None


def _finite(x):
    return x is not None and math.isfinite(x)
