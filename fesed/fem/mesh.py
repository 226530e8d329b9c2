"""Column meshes: a gmsh box with periodic faces and named boundaries, cached on disk.

The box is [0, Lx] x [0, Ly] x [0, Lz] (the seed's column is 4 x 4 x 6 mm). Opposite faces
of every periodic axis get identical node sets (``setPeriodic`` with a translation), which
the periodic constraints of the fluid solver need. Facet tags name the six sides.
A mesh is made once per (size, cell size, periodicity, interior planes, gmsh version) and kept in
``meshes/``, beside a ``.json`` with the generator's settings and the file's SHA-256: a cached
file that does not match its key is made again. Generation is deterministic (one thread, a
fixed random seed, no user option files, the periodic node pairs written in sorted order),
so the same key gives the same bytes whatever the launcher, ranks or earlier meshes.
Interior planes z = const (``planes_z``) are faces of the mesh: a porous block's top and
bottom, so that the cell-volume porosity (fesed/coupling/cells.py) jumps across mesh faces,
not inside cells.
"""

import hashlib
import json
import pathlib

import numpy as np

#: Facet tags of the six sides.
FACETS = {"bottom": 1, "top": 2, "x0": 3, "x1": 4, "y0": 5, "y1": 6}
FLUID = 1
MESH_DIR = pathlib.Path(__file__).resolve().parents[2] / "meshes"


def gmsh_version():
    """The generator's version: it is part of a cached mesh's key (4.8 and 4.13 mesh the same
    box differently, measured: 37,642 against 36,903 Taylor-Hood dofs at h = 0.4 mm)."""
    import gmsh

    return gmsh.__version__


def mesh_name(size, cell_size, periodic, planes_z=(), kind="unstructured"):
    key = f"{tuple(float(s) for s in size)}|{float(cell_size)}|{tuple(bool(p) for p in periodic)}"
    if len(planes_z):
        key += f"|z={tuple(float(z) for z in planes_z)}"
    if kind == "structured":
        key += "|structured"
    else:
        key += f"|gmsh {gmsh_version()}"
    digest = hashlib.sha1(key.encode()).hexdigest()[:10]
    return f"column_{size[0]:.3g}x{size[1]:.3g}x{size[2]:.3g}_h{cell_size:.3g}_{digest}.msh"


def layers(length, cell_size):
    """Cells along an edge of a structured mesh: the nearest whole number to length / h, at
    least one."""
    return max(1, int(round(length / cell_size)))


def make_column_msh(path, size, cell_size, periodic=(True, True, False), planes_z=(), kind="unstructured"):
    """Write a tetrahedral gmsh mesh of the column to ``path`` (serial; call on one rank).

    ``planes_z``: heights strictly inside (0, Lz) that must be mesh faces; the column is then
    built as stacked boxes fragmented into one conforming mesh. ``kind``: "unstructured"
    (Delaunay, cell size h) or "structured" (transfinite: round(L/h) equal layers along every
    edge, each hexahedron split into six tetrahedra)."""
    import gmsh

    lx, ly, lz = map(float, size)
    cuts = sorted(float(z) for z in planes_z)
    if any(not 0.0 < z < lz for z in cuts):
        raise ValueError(f"planes_z = {cuts} must lie strictly inside (0, {lz:g}) m")
    levels = [0.0, *cuts, lz]
    gmsh.initialize([], readConfigFiles=False)
    for option, value in GMSH_OPTIONS.items():
        gmsh.option.setNumber(option, value)
    gmsh.model.add("column")
    occ = gmsh.model.occ
    boxes = [occ.addBox(0, 0, z0, lx, ly, z1 - z0) for z0, z1 in zip(levels[:-1], levels[1:])]
    if len(boxes) > 1:
        occ.fragment([(3, boxes[0])], [(3, b) for b in boxes[1:]])
    occ.synchronize()
    volumes = [tag for _, tag in gmsh.model.getEntities(3)]
    faces = {name: [] for name in FACETS}
    centres = {}
    tol = 1e-9 * max(size)
    for dim, tag in gmsh.model.getEntities(2):
        c = gmsh.model.occ.getCenterOfMass(dim, tag)
        centres[tag] = c
        for name, axis, value in (("bottom", 2, 0), ("top", 2, lz), ("x0", 0, 0), ("x1", 0, lx),
                                  ("y0", 1, 0), ("y1", 1, ly)):
            if abs(c[axis] - value) < tol:
                faces[name].append(tag)
    for name, tags in faces.items():
        gmsh.model.addPhysicalGroup(2, tags, FACETS[name])
        gmsh.model.setPhysicalName(2, FACETS[name], name)
    gmsh.model.addPhysicalGroup(3, volumes, FLUID)
    gmsh.model.setPhysicalName(3, FLUID, "fluid")
    for axis, (lo, hi), length in ((0, ("x0", "x1"), lx), (1, ("y0", "y1"), ly), (2, ("bottom", "top"), lz)):
        if periodic[axis]:
            shift = np.eye(4)
            shift[axis, 3] = length
            for slave in faces[hi]:            # each face to the one it is a translate of
                target = np.array(centres[slave]) - length * np.eye(3)[axis]
                master = min(faces[lo], key=lambda t: np.linalg.norm(np.array(centres[t]) - target))
                gmsh.model.mesh.setPeriodic(2, [slave], [master], shift.ravel().tolist())
    gmsh.option.setNumber("Mesh.CharacteristicLengthMin", cell_size)
    gmsh.option.setNumber("Mesh.CharacteristicLengthMax", cell_size)
    if kind == "structured":
        _transfinite(cell_size)
    gmsh.model.mesh.generate(3)
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.msh")
    gmsh.write(str(tmp))
    gmsh.model.remove()
    gmsh.finalize()
    tmp.write_text(_sorted_periodic(tmp.read_text()))
    tmp.replace(path)
    return path


def _transfinite(cell_size):
    """Mark every curve, surface and volume of the current model transfinite (a structured
    mesh: the same nodes and cells from every gmsh version, measured 4.8 against 4.13)."""
    import gmsh

    for _, tag in gmsh.model.getEntities(1):
        bbox = np.array(gmsh.model.getBoundingBox(1, tag))       # (x0, y0, z0, x1, y1, z1)
        gmsh.model.mesh.setTransfiniteCurve(tag, layers(np.max(bbox[3:] - bbox[:3]), cell_size) + 1)
    for _, tag in gmsh.model.getEntities(2):
        gmsh.model.mesh.setTransfiniteSurface(tag)
    for _, tag in gmsh.model.getEntities(3):
        gmsh.model.mesh.setTransfiniteVolume(tag)


#: gmsh settings that make generation reproducible (and quiet).
GMSH_OPTIONS = {"General.Terminal": 0, "General.NumThreads": 1, "Mesh.MaxNumThreads1D": 1,
                "Mesh.MaxNumThreads2D": 1, "Mesh.MaxNumThreads3D": 1, "Mesh.RandomSeed": 1,
                "Mesh.Algorithm": 6, "Mesh.Algorithm3D": 1, "Mesh.MshFileVersion": 4.1}


def _sorted_periodic(text):
    """The .msh text with each periodic entity's node pairs in sorted order (gmsh writes them
    in a hash map's order, which differs from run to run for the same mesh)."""
    head, sep, rest = text.partition("$Periodic\n")
    if not sep:
        return text
    body, end, tail = rest.partition("$EndPeriodic")
    lines = body.splitlines()
    out, i = [lines[0]], 1                         # the number of periodic links
    for _ in range(int(lines[0])):
        out += lines[i:i + 3]                      # entity line, affine line, node count
        count = int(lines[i + 2])
        pairs = sorted(lines[i + 3:i + 3 + count], key=lambda line: tuple(map(int, line.split())))
        out += pairs
        i += 3 + count
    out += lines[i:]
    return head + sep + "\n".join(out) + "\n" + end + tail


def _settings(size, cell_size, periodic, planes_z, kind):
    out = {"size": [float(v) for v in size], "cell_size": float(cell_size), "periodic": [bool(v) for v in periodic],
           "planes_z": [float(z) for z in planes_z], "gmsh": GMSH_OPTIONS, "kind": kind}
    if kind != "structured":
        out["gmsh_version"] = gmsh_version()
    return out


def _digest(path):
    return hashlib.sha256(pathlib.Path(path).read_bytes()).hexdigest()


def cached_mesh_is_valid(path, size, cell_size, periodic, planes_z=(), kind="unstructured"):
    """True when ``path`` and its ``.json`` exist and match the settings and the file's hash."""
    path = pathlib.Path(path)
    meta = path.with_suffix(".json")
    if not (path.exists() and meta.exists()):
        return False
    try:
        data = json.loads(meta.read_text())
    except ValueError:
        return False
    return (data.get("settings") == _settings(size, cell_size, periodic, planes_z, kind)
            and data.get("sha256") == _digest(path))


def column_mesh_file(size, cell_size, periodic=(True, True, False), comm=None, directory=MESH_DIR, planes_z=(),
                     kind="unstructured"):
    """Path of the cached mesh, made on rank 0 if it is not there yet (collective if comm)."""
    path = pathlib.Path(directory) / mesh_name(size, cell_size, periodic, planes_z, kind)
    rank = comm.Get_rank() if comm is not None else 0
    if rank == 0 and not cached_mesh_is_valid(path, size, cell_size, periodic, planes_z, kind):
        make_column_msh(path, size, cell_size, periodic, planes_z, kind)
        meta = {"settings": _settings(size, cell_size, periodic, planes_z, kind), "sha256": _digest(path)}
        path.with_suffix(".json").write_text(json.dumps(meta, indent=1) + "\n")
    if comm is not None:
        comm.Barrier()
    return path


def column_mesh(comm, size, cell_size, periodic=(True, True, False), path=None, planes_z=(), kind="unstructured"):
    """(mesh, cell_tags, facet_tags) of the column on ``comm``: from ``path`` or the cache."""
    from fesed.fem.compat import read_gmsh

    path = path or column_mesh_file(size, cell_size, periodic, comm, planes_z=planes_z, kind=kind)
    return read_gmsh(path, comm)
