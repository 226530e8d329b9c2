"""The FEM fluid (issue 4): column meshes, and, later, the volume-averaged Navier-Stokes solver."""
