"""fesed: coupled fluid-particle sedimentation.

A FEniCSx volume-averaged Navier-Stokes solver coupled to a Numba DEM (DEM-CFD), and a
meshless SPH-DEM solver, compared on the scenes of Ebrahimi et al., "Comparison of coupled
DEM-CFD and SPH-DEM methods in single and multiple particle sedimentation test cases".
All quantities are SI.
"""

__version__ = "0.1.0"
