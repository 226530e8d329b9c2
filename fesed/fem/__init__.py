"""The FEM fluid: column meshes, the volume-averaged Navier-Stokes solver (Taylor-Hood P2-P1,
periodic by dolfinx_mpc constraints), and the one module of dolfinx calls (compat.py)."""
