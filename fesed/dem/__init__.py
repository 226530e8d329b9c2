"""The discrete element method: spheres, contacts, walls, neighbour lists, integration.

Physics kernels here do not import mpi4py; moving particles between ranks is
:mod:`fesed.dem.decomposition`'s job alone.
"""
