r"""Particles to the ranks whose part of the mesh they reach, and per-particle sums back.

The DEM owns its particles by slabs (fesed/dem/decomposition.py), the fluid owns its mesh by
slabs of another axis (fesed/fem/compat.py); the two are not aligned. Each rank's part of the
mesh is summarised once by the bounding box of what it owns (P1 nodes for the kernel, cells for
the particle-in-cell grid) and every rank learns every box (one allgather of 6 numbers per
rank). A particle goes to each rank whose box it can reach: the periodic distance from its
centre to the box is at most the ``reach`` on every axis (the kernel radius, or a grid cell's
extent), a necessary condition for any weight to be non-zero. So a rank receives the particles
over its part of the mesh plus a reach-wide halo: O(N/P + halo) records, not N.

:meth:`Router.forward` sends per-particle values along the last route; :meth:`Router.backward`
returns per-record values to the particles' owners and adds them in rank order, so the sum a
particle gets differs between rank counts only by summation order. Both are one
``Alltoallv`` each; the counts travel once per route (one ``Alltoall``).
"""

import numpy as np

#: relative widening of the reach, so that round-off never drops a record a weight needs
REACH_SLACK = 1e-9


class Router:
    """Routes this rank's particles to the mesh ranks they reach (module docstring).

    ``lo``, ``hi``: the bounding box of this rank's part of the mesh [m] (``lo > hi`` when
    it owns nothing); ``reach``: (3,) [m]; ``box``, ``periodic``: the domain.
    """

    def __init__(self, comm, lo, hi, reach, box, periodic):
        self.comm = comm
        self.size, self.rank = comm.Get_size(), comm.Get_rank()
        mine = np.concatenate([np.asarray(lo, float), np.asarray(hi, float)])
        boxes = np.asarray(comm.allgather(mine)) if self.size > 1 else mine[None, :]
        self.lo, self.hi = boxes[:, :3], boxes[:, 3:]
        self.reach = np.asarray(reach, float) * (1.0 + REACH_SLACK) + REACH_SLACK * np.asarray(box, float)
        self.box = np.asarray(box, float)
        self.periodic = np.asarray(periodic, bool)
        self.bytes_sent = 0          # to other ranks, over the run
        self.records = 0             # held by this rank at the last route (its own included)

    def reaches(self, x, r):
        """Mask of the positions (n, 3) that reach rank ``r``'s box."""
        if np.any(self.lo[r] > self.hi[r]):
            return np.zeros(len(x), bool)
        ok = np.ones(len(x), bool)
        for k in range(3):
            lo, hi, L = self.lo[r, k], self.hi[r, k], self.box[k]
            d = np.full(len(x), np.inf)
            for s in ((0.0, -L, L) if self.periodic[k] else (0.0,)):     # the nearest image
                d = np.minimum(d, np.maximum(lo - x[:, k] - s, 0.0) + np.maximum(x[:, k] + s - hi, 0.0))
            ok &= d <= self.reach[k]
        return ok

    def route(self, x):
        """Decide where each of this rank's particles (n, 3) goes; returns their records on this rank
        (m, 3): the positions of every particle that reaches this rank's box, by source rank."""
        x = np.ascontiguousarray(x, float).reshape(-1, 3)
        self.n_own = len(x)
        if self.size == 1:
            self.records = len(x)
            return x.copy()
        send = [np.flatnonzero(self.reaches(x, r)) for r in range(self.size)]
        self.send_index = np.concatenate(send)
        self.send_counts = np.array([len(s) for s in send], np.int64)
        self.recv_counts = np.empty(self.size, np.int64)
        self.comm.Alltoall(self.send_counts, self.recv_counts)
        self.records = int(self.recv_counts.sum())
        self.bytes_sent += 8 * (self.size - 1)
        return self.forward(x)

    def forward(self, values):
        """Per-particle values (n, ...) -> per-record values (m, ...) along the last route."""
        values = np.ascontiguousarray(values, float)
        if self.size == 1:
            return values.copy()
        width = int(np.prod(values.shape[1:], dtype=np.int64))
        out = self._alltoallv(values.reshape(self.n_own, width)[self.send_index], self.send_counts,
                              self.recv_counts, width)
        return out.reshape((self.records, *values.shape[1:]))

    def backward(self, partials):
        """Per-record values (m, ...) -> per-particle sums (n, ...), added in rank order."""
        partials = np.ascontiguousarray(partials, float)
        if self.size == 1:
            return partials.copy()
        width = int(np.prod(partials.shape[1:], dtype=np.int64))
        back = self._alltoallv(partials.reshape(self.records, width), self.recv_counts, self.send_counts, width)
        out = np.zeros((self.n_own, width))
        first = 0
        for count in self.send_counts:           # rank order: the same sum whatever the arrival order
            rows = self.send_index[first:first + count]
            out[rows] += back[first:first + count]
            first += count
        return out.reshape((self.n_own, *partials.shape[1:]))

    def _alltoallv(self, send, send_counts, recv_counts, width):
        from mpi4py import MPI

        send = np.ascontiguousarray(send, float)
        recv = np.empty((int(recv_counts.sum()), width))
        sc, rc = send_counts * width, recv_counts * width
        sd = np.concatenate(([0], np.cumsum(sc)[:-1]))
        rd = np.concatenate(([0], np.cumsum(rc)[:-1]))
        self.comm.Alltoallv([send, (sc, sd), MPI.DOUBLE], [recv, (rc, rd), MPI.DOUBLE])
        self.bytes_sent += 8 * int(sc.sum() - sc[self.rank])
        return recv
