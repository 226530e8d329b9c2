"""Small DEM scenes for the mechanics tests."""

import math

import numpy as np

from fesed.dem.contact_laws import ContactParameters
from fesed.dem.simulation import DEMConfig, DEMSimulation, walls_of_box

D = 1.0e-4
RHO = 2500.0
MASS = RHO * math.pi / 6 * D**3
CONTACT = ContactParameters(stiffness=100.0, restitution=0.9, friction=0.5)


def make_sim(comm, box, periodic, contact=CONTACT, dt=None, walls=None, skin=0.0, **kw):
    dt = dt or contact.contact_time(MASS / 2) / 50
    walls = walls_of_box(box, periodic) if walls is None else walls
    cfg = DEMConfig(box=box, periodic=periodic, dt=dt, contact=contact, walls=walls, skin=skin)
    return DEMSimulation(comm, cfg, **kw)


def crossing_time(t, gap):
    """Linear interpolation of the first sign change of ``gap`` after index 0."""
    s = np.sign(gap)
    k = np.flatnonzero(s[1:] != s[:-1])[0]
    return t[k] - gap[k] * (t[k + 1] - t[k]) / (gap[k + 1] - gap[k])
