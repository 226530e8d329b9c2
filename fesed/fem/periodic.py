"""Periodic constraints for the Taylor-Hood column, with the dolfinx_mpc 0.5 workaround.

``create_periodic_constraint_*`` on the blocked velocity sub-space of a mixed space gives
wrong slaves without any error (an upstream dolfinx_mpc bug, fixed only in 0.11; docs/platform.md).
So each velocity component ``W.sub(0).sub(i)`` and the pressure ``W.sub(1)`` are constrained
separately, with ONE relation that maps x = Lx, y = Ly (and z = Lz) together: the (Lx, Ly, z)
edge goes straight to (0, 0, z) and no slave is also a master. The Dirichlet conditions are passed so
that wall dofs on periodic edges are not made slaves.
"""

import numpy as np


def periodic_constraint(W, box, periodic, bcs):
    """A finalized ``dolfinx_mpc.MultiPointConstraint`` making W periodic along any of x, y, z
    (one relation for all periodic axes, so edges and corners go straight to the origin's)."""
    import dolfinx_mpc

    axes = [k for k in (0, 1, 2) if periodic[k]]
    tol = 1e-9 * max(box)

    def on_slave_side(x):
        mask = np.zeros(x.shape[1], dtype=bool)
        for k in axes:
            mask |= np.isclose(x[k], box[k], atol=tol)
        return mask

    def to_master(x):
        out = x.copy()
        for k in axes:
            out[k] = np.where(np.isclose(x[k], box[k], atol=tol), x[k] - box[k], x[k])
        return out

    mpc = dolfinx_mpc.MultiPointConstraint(W)
    if axes:
        for i in range(W.mesh.geometry.dim):
            mpc.create_periodic_constraint_geometrical(W.sub(0).sub(i), on_slave_side, to_master, bcs)
        mpc.create_periodic_constraint_geometrical(W.sub(1), on_slave_side, to_master, bcs)
    mpc.finalize()
    return mpc
