"""The superficial velocity an inlet feeds, as a function of time (``[domain]`` inlet keys).

``flow_velocity`` U [m/s], reached linearly over ``flow_ramp`` [s] from 0 when a ramp is
given; or ``flow_schedule`` [[t0, U0], [t1, U1], ...]: linear between the points, U0 before
t0 and the last value after the last point (two points at one time make a step; a staircase
of held values is a ΔP–U sweep).
"""

import numpy as np


def superficial_velocity(domain, t):
    """U(t) [m/s, along +z] of ``domain`` (a :class:`fesed.config.schema.Domain` with an inlet)."""
    if domain.flow_schedule is not None:
        times, values = np.asarray(domain.flow_schedule, float).T
        return float(_staircase_interp(t, times, values))
    ramp = domain.flow_ramp
    scale = 1.0 if not ramp else min(1.0, t / ramp)
    return domain.flow_velocity * scale


def _staircase_interp(t, times, values):
    """Linear interpolation that takes the later value where two points share a time."""
    k = int(np.searchsorted(times, t, side="right"))
    if k == 0:
        return values[0]
    if k == len(times):
        return values[-1]
    t0, t1 = times[k - 1], times[k]
    return values[k - 1] + (values[k] - values[k - 1]) * (t - t0) / (t1 - t0)
