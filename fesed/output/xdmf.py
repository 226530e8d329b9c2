"""XDMF time series of particle clouds (ParaView: open the ``.xdmf``; Point Gaussian view).

Rank 0 writes all particles, gathered by id, into one HDF5 file, one group per output time,
and rewrites the small XDMF index after every time so that a killed run leaves a valid file
up to its last completed output. Polyvertex topology with an explicit connectivity item
(without it ParaView loads zero cells).
"""

import pathlib
from xml.sax.saxutils import escape

import numpy as np


class ParticleXDMF:
    """``particles.xdmf`` + ``particles.h5`` in ``directory``; a no-op on ranks other than 0."""

    def __init__(self, directory, rank=0, name="particles", keep_steps=None):
        """``keep_steps`` (a restart): keep the first ``keep_steps`` output times of the
        existing file and append after them."""
        self.rank = rank
        self.dir = pathlib.Path(directory)
        self.h5_path = self.dir / f"{name}.h5"
        self.xdmf_path = self.dir / f"{name}.xdmf"
        self.steps = []      # (time, n, attribute names and shapes)
        if rank != 0:
            return
        import h5py

        if keep_steps is None:
            self._h5 = h5py.File(self.h5_path, "w")
            return
        self._h5 = h5py.File(self.h5_path, "a")
        for k in range(keep_steps):
            g = self._h5[f"step_{k}"]
            meta = [(key, g[key].shape, "Int" if g[key].dtype.kind in "iu" else "Float")
                    for key in g.attrs["attributes"]]
            self.steps.append((float(g.attrs["time"]), g["x"].shape[0], meta))
        k = keep_steps
        while f"step_{k}" in self._h5:
            del self._h5[f"step_{k}"]
            k += 1
        self._h5.flush()
        self._write_index()

    def write(self, time, positions, attributes):
        """One output time: ``positions`` (n, 3) [m], ``attributes`` name -> (n,) or (n, 3)."""
        if self.rank != 0:
            return
        k = len(self.steps)
        g = self._h5.create_group(f"step_{k}")
        n = positions.shape[0]
        g["x"] = np.asarray(positions, float)
        g["connectivity"] = np.arange(n, dtype=np.int64)
        meta = []
        for name, values in attributes.items():
            arr = np.asarray(values)
            g[name] = arr
            meta.append((name, arr.shape, "Int" if arr.dtype.kind in "iu" else "Float"))
        g.attrs["time"] = float(time)
        g.attrs["attributes"] = [m[0] for m in meta]
        self._h5.flush()
        self.steps.append((float(time), n, meta))
        self._write_index()

    def _write_index(self):
        h5 = self.h5_path.name
        grids = []
        for k, (t, n, meta) in enumerate(self.steps):
            attrs = []
            for name, shape, kind in meta:
                dims = " ".join(map(str, shape))
                typ = "Vector" if len(shape) == 2 and shape[1] == 3 else "Scalar"
                prec = 8
                attrs.append(
                    f'      <Attribute Name="{escape(name)}" AttributeType="{typ}" Center="Node">\n'
                    f'        <DataItem Dimensions="{dims}" NumberType="{kind}" Precision="{prec}" Format="HDF">'
                    f'{h5}:/step_{k}/{name}</DataItem>\n      </Attribute>')
            grids.append(
                f'    <Grid Name="step_{k}" GridType="Uniform">\n'
                f'      <Time Value="{t!r}"/>\n'
                f'      <Topology TopologyType="Polyvertex" NumberOfElements="{n}" NodesPerElement="1">\n'
                f'        <DataItem Dimensions="{n}" NumberType="Int" Precision="8" Format="HDF">{h5}:/step_{k}/connectivity</DataItem>\n'
                f'      </Topology>\n'
                f'      <Geometry GeometryType="XYZ">\n'
                f'        <DataItem Dimensions="{n} 3" NumberType="Float" Precision="8" Format="HDF">{h5}:/step_{k}/x</DataItem>\n'
                f'      </Geometry>\n' + "\n".join(attrs) + "\n    </Grid>")
        text = ('<?xml version="1.0"?>\n<Xdmf Version="3.0">\n  <Domain>\n'
                '  <Grid Name="particles" GridType="Collection" CollectionType="Temporal">\n'
                + "\n".join(grids) + "\n  </Grid>\n  </Domain>\n</Xdmf>\n")
        tmp = self.xdmf_path.with_suffix(".xdmf.tmp")
        tmp.write_text(text)
        tmp.replace(self.xdmf_path)

    def close(self):
        if self.rank == 0 and self._h5:
            self._h5.close()
            self._h5 = None


class FieldXDMF:
    """Fluid fields as an XDMF time series (ParaView: open ``fluid.xdmf``), from any rank count.

    Velocity is interpolated to P1 explicitly: dolfinx 0.5.2 silently writes a P2 field's
    vertex values only. Every field given to :meth:`write` is written at that time. The file
    is opened in append mode for each output time and closed after it, so the HDF5 data is
    on disk and a killed run leaves a valid file up to its last output.

    ``keep_until`` (a restart): keep the output times <= ``keep_until`` [s] of the existing
    file (the rest, written after the last checkpoint, is removed) and append after them.
    """

    def __init__(self, directory, mesh, name="fluid", keep_until=None):
        from fesed.fem.compat import scalar_space, vector_space, xdmf_file

        self.path = pathlib.Path(directory) / f"{name}.xdmf"
        self.comm = mesh.comm
        if keep_until is None:
            with xdmf_file(self.comm, self.path, "w") as f:
                f.write_mesh(mesh)
        else:
            if self.comm.Get_rank() == 0:
                drop_times_after(self.path, keep_until)
            self.comm.Barrier()
        self._p1v = vector_space(mesh, 1)
        self._p1 = scalar_space(mesh, 1)
        self._out = {}

    def write(self, time, **fields):
        from dolfinx import fem

        from fesed.fem.compat import xdmf_file

        for name, f in fields.items():
            if name not in self._out:
                space = self._p1v if f.ufl_shape else self._p1
                self._out[name] = fem.Function(space, name=name)
            self._out[name].interpolate(f)
        with xdmf_file(self.comm, self.path, "a") as out:
            for name in fields:
                out.write_function(self._out[name], float(time))

    def close(self):
        pass


def drop_times_after(xdmf_path, t_keep):
    """Remove from a temporal XDMF file (and its HDF5 data) every time > ``t_keep`` [s]."""
    import xml.etree.ElementTree as ET

    import h5py

    ET.register_namespace("xi", "http://www.w3.org/2001/XInclude")
    xdmf_path = pathlib.Path(xdmf_path)
    tree = ET.parse(xdmf_path)
    datasets = []
    for series in tree.iter("Grid"):
        if series.get("CollectionType") != "Temporal":
            continue
        for grid in list(series.findall("Grid")):
            t = grid.find("Time")
            if t is not None and float(t.get("Value")) > t_keep * (1 + 1e-12) + 1e-300:
                datasets += [(item.text or "").strip() for item in grid.iter("DataItem")]
                series.remove(grid)
    tmp = xdmf_path.with_suffix(".xdmf.tmp")
    tree.write(tmp, xml_declaration=True, encoding="utf-8")
    tmp.replace(xdmf_path)
    by_file = {}
    for ref in datasets:
        if ":" in ref:
            h5, inner = ref.split(":", 1)
            by_file.setdefault(h5, set()).add(inner)
    for h5, inner in by_file.items():
        with h5py.File(xdmf_path.parent / h5, "a") as f:
            for path in inner:
                if path in f:
                    del f[path]
