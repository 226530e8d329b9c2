"""Every dolfinx call whose spelling changed after 0.5.2, in one place.

Porting fesed to a newer Debian's dolfinx should touch this file only (see
shared/PLATFORM.md: ``io.gmshio`` became ``io.gmsh`` in 0.10, ``BoundingBoxTree`` became
``bb_tree``, ``FunctionSpace`` became ``functionspace``, ...).
"""


def read_gmsh(path, comm, gdim=3):
    """(mesh, cell_tags, facet_tags) from a ``.msh`` file read on rank 0 and distributed.

    ``gmshio.read_from_msh`` of dolfinx 0.5.2 is broken (it returns an undefined name), so
    the file is opened into the gmsh model on rank 0 and converted with ``model_to_mesh``.
    """
    import gmsh
    from dolfinx.io import gmshio

    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    if comm.Get_rank() == 0:
        gmsh.open(str(path))
    try:
        return gmshio.model_to_mesh(gmsh.model, comm, 0, gdim=gdim)
    finally:
        gmsh.finalize()
