"""fesed: coupled fluid-particle sedimentation.

A FEniCSx volume-averaged Navier-Stokes solver coupled to a Numba DEM (DEM-CFD), and a
meshless SPH-DEM solver, compared on the scenes of Ebrahimi et al., "Comparison of coupled
DEM-CFD and SPH-DEM methods in single and multiple particle sedimentation test cases".
All quantities are SI. For scripts: :func:`load_case` and :func:`run` (fesed/api.py).
"""

__version__ = "0.1.0"

import os as _os

# One OpenMP thread per MPI rank. Debian's hypre (BoomerAMG, the fluid solver's pressure
# block) is built with OpenMP and would otherwise start one thread per core in every rank:
# 2 ranks x 2 threads on 2 cores. Runs like that failed intermittently with "Error in HYPRE
# solver, error code 1" on one rank (the other then waits forever). libgomp reads the
# variable when PETSc loads it, so this must run before petsc4py is imported.
_os.environ.setdefault("OMP_NUM_THREADS", "1")

from fesed.api import RunResult, load_case, run  # noqa: E402  (after the thread setting above)

__all__ = ["RunResult", "load_case", "run", "__version__"]
