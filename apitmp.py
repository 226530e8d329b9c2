import numpy as np
from mpi4py import MPI
from dolfinx import fem, mesh as dm
import dolfinx
from fesed.fem.compat import taylor_hood_space
from fesed.fem.periodic import periodic_constraint
msh = dm.create_box(MPI.COMM_WORLD, [[0,0,0],[1,1,1]], [3,3,3])
W = taylor_hood_space(msh)
V, _ = W.sub(0).collapse()
fdim=2
facets = dm.locate_entities_boundary(msh, 2, lambda x: np.isclose(x[2], 0))
dofs = fem.locate_dofs_topological((W.sub(0), V), 2, facets)
bc = fem.dirichletbc(fem.Function(V), dofs, W.sub(0))
print("dof_indices", type(bc.dof_indices()), [type(x) for x in bc.dof_indices()], bc.dof_indices()[1] if isinstance(bc.dof_indices(), tuple) else None)
mpc = periodic_constraint(W, (1,1,1), (True,True,False), [bc])
print("slaves", type(mpc.slaves), len(mpc.slaves))
m = mpc.masters
print("masters", type(m), [a for a in dir(m) if not a.startswith('_')])
c = mpc.coefficients()
print("coeffs", type(c), [type(x) for x in c] if isinstance(c, tuple) else None)
print(np.unique(c[0]))
fs = mpc.function_space
print("fs imap", fs.dofmap.index_map.size_local, fs.dofmap.index_map.num_ghosts, W.dofmap.index_map.size_local, W.dofmap.index_map.num_ghosts)
print("needs dof trans", W.element.needs_dof_transformations)
print("owners", [a for a in dir(mpc) if not a.startswith('__')])
