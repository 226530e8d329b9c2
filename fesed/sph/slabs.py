"""Slab decomposition of SPH particles along x: ownership, migration and ghost halos.

The DEM's idea (fesed/dem/decomposition.py) for particles that interact through kernel sums:
rank r owns the particles with ``r Lx/P <= x < (r+1) Lx/P`` at the moment the neighbour lists
are built (fesed/sph/fluid.py migrates them then), and holds as *ghosts* copies of the other
ranks' particles within the halo width of its slab (the lists' cut-off), by the minimum image
along a periodic x. A ghost keeps its owner's coordinates: the kernel sums take the minimum
image themselves (fesed/sph/neighbours.py), so no shifted copies are needed, a particle is a
ghost on a rank at most once, and one rank has no ghosts at all. The ghost set is fixed
between rebuilds; its fields are refreshed from the owners with one ``Alltoallv`` per phase.

Sums come out bitwise the same on any number of ranks because every neighbour list is sorted
by global particle id (fesed/sph/neighbours.py ``sort_lists``) and a ghost's values are
copies of its owner's.
"""

import dataclasses

import numpy as np


@dataclasses.dataclass
class HaloPlan:
    """Which owned rows go to which rank as ghosts, and how many ghosts come from each."""

    send: list          # per rank: indices into the owned rows (empty for this rank)
    recv_counts: list   # per rank: rows received from it

    @property
    def n_ghosts(self):
        return int(sum(self.recv_counts))


class Slabs:
    """Slabs along x of the box over ``comm``."""

    def __init__(self, comm, box, periodic):
        self.comm = comm
        self.size, self.rank = comm.Get_size(), comm.Get_rank()
        self.box = np.asarray(box, float)
        self.periodic_x = bool(periodic[0])
        edges = self.box[0] * np.arange(self.size + 1) / self.size
        self.bounds = [(float(edges[r]), float(edges[r + 1])) for r in range(self.size)]

    def owner(self, x0):
        """The rank whose slab holds x-coordinates ``x0`` (clipped to the box; wrapped if periodic)."""
        x0 = np.asarray(x0, float)
        if self.periodic_x:
            x0 = np.mod(x0, self.box[0])
        return np.clip(np.floor(x0 * self.size / self.box[0]).astype(np.int64), 0, self.size - 1)

    def distance(self, x0, r):
        """Distance [m] along x from ``x0`` to rank r's slab (0 inside; minimum image if periodic)."""
        lo, hi = self.bounds[r]
        x0 = np.asarray(x0, float)
        d = np.maximum(lo - x0, 0.0) + np.maximum(x0 - hi, 0.0)
        if self.periodic_x:
            for shift in (-self.box[0], self.box[0]):
                y = x0 + shift
                d = np.minimum(d, np.maximum(lo - y, 0.0) + np.maximum(y - hi, 0.0))
        return d

    # -- at a rebuild (pickled all-to-all: a few times per thousand steps) -------------------
    def migrate(self, rows, x0):
        """``rows`` (name -> array, owned rows) after sending each row to the owner of its
        ``x0``; the owned rows come back sorted by ``rows["gid"]``. Collective."""
        if self.size == 1:
            return rows
        owner = self.owner(x0)
        outgoing = [{k: v[owner == r] for k, v in rows.items()} for r in range(self.size)]
        incoming = self.comm.alltoall(outgoing)
        out = {k: np.concatenate([part[k] for part in incoming]) for k in rows}
        order = np.argsort(out["gid"], kind="stable")
        return {k: v[order] for k, v in out.items()}

    def plan(self, x0, halo):
        """The :class:`HaloPlan` of owned rows at x-coordinates ``x0`` for halo width ``halo`` [m]."""
        send = []
        for r in range(self.size):
            if r == self.rank:
                send.append(np.empty(0, np.int64))
            else:
                send.append(np.flatnonzero(self.distance(x0, r) < halo))
        counts = [len(s) for s in send]
        recv = self.comm.alltoall(counts) if self.size > 1 else [0]
        return HaloPlan(send, [int(c) for c in recv])

    def ghosts(self, plan, rows):
        """The ghost rows (name -> array) that ``plan`` brings: all fields, in the order of the
        sending ranks. Collective."""
        if self.size == 1:
            return {k: v[:0] for k, v in rows.items()}
        outgoing = [{k: v[idx] for k, v in rows.items()} for idx in plan.send]
        incoming = self.comm.alltoall(outgoing)
        return {k: np.concatenate([part[k] for part in incoming]) for k in rows}

    # -- every phase --------------------------------------------------------------------------
    def refresh(self, plan, arrays, own_first, ghost_first):
        """Owners' rows ``own_first + plan.send`` of each array into the ghost rows from
        ``ghost_first`` on (the layout of :meth:`ghosts`), with one ``Alltoallv``. Collective."""
        if self.size == 1:
            return
        from mpi4py import MPI

        idx = own_first + np.concatenate(plan.send)
        widths = [int(np.prod(a.shape[1:])) for a in arrays]
        width = sum(widths)
        sendbuf = np.empty((len(idx), width))
        c = 0
        for a, w in zip(arrays, widths):
            sendbuf[:, c:c + w] = a[idx].reshape(len(idx), w)
            c += w
        recvbuf = np.empty((plan.n_ghosts, width))
        scounts = np.array([len(s) for s in plan.send]) * width
        rcounts = np.array(plan.recv_counts) * width
        sdispl = np.concatenate([[0], np.cumsum(scounts)[:-1]])
        rdispl = np.concatenate([[0], np.cumsum(rcounts)[:-1]])
        self.comm.Alltoallv([sendbuf, (scounts, sdispl), MPI.DOUBLE], [recvbuf, (rcounts, rdispl), MPI.DOUBLE])
        c = 0
        n = plan.n_ghosts
        for a, w in zip(arrays, widths):
            a[ghost_first:ghost_first + n] = recvbuf[:, c:c + w].reshape((n, *a.shape[1:]))
            c += w

    def gather(self, gid, values, total):
        """Every rank's owned ``values`` (rows with global ids ``gid``) as one array of ``total``
        rows in id order, on every rank. Collective."""
        if self.size == 1 and len(gid) == total and np.array_equal(gid, np.arange(total)):
            return values.copy()
        parts = self.comm.allgather((gid, values))
        out = np.empty((total, *values.shape[1:]), values.dtype)
        for g, v in parts:
            out[g] = v
        return out
