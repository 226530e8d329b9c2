"""Builders of the coupling effects: both only carry their parameters to the coupled run."""


def two_way(params, case):
    """``two_way``: the coupled run (fesed/runs/dem_cfd.py) reads the parameters."""
    return params


def pressure_gradient(params, case):
    """``pressure_gradient``: -V grad p of the solved fluid, applied by the coupled run."""
    return params
