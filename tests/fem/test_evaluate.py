"""Point evaluation in parallel (fesed.fem.compat.evaluate): every point found exactly once."""

import numpy as np

from fesed.fem.compat import evaluate, scalar_space
from fesed.fem.mesh import column_mesh, column_mesh_file

BOX = (4e-3, 4e-3, 6e-3)


def linear(x):
    return 1.0 + 200.0 * x[0] + 300.0 * x[1] - 100.0 * x[2]


def test_vertices_boundary_round_off_and_outside_points(comm, shared_tmp):
    """A P1 function of a linear field is exact everywhere, so every value is known: at every
    mesh vertex (where compute_colliding_cells can miss), at points a round-off outside the
    faces, and NaN outside, on dolfinx 0.5.2 and 0.9 alike. Without the closest-cell fallback 30 of these 313 points
    came back NaN on 2 ranks."""
    from dolfinx import fem

    d = str(shared_tmp("evaluate"))
    mesh, _, _ = column_mesh(comm, BOX, 1e-3, path=column_mesh_file(BOX, 1e-3, (True, True, False), comm, directory=d))
    f = fem.Function(scalar_space(mesh, 1))
    f.interpolate(linear)
    vertices = np.vstack(comm.allgather(mesh.geometry.x))
    rng = np.random.default_rng(0)
    faces = rng.uniform(0, 1, (60, 3)) * np.asarray(BOX)
    for k in range(60):                                  # on a face, or 1e-15 m outside it
        axis = k % 3
        faces[k, axis] = (BOX[axis] if k % 2 else 0.0) + (1e-15 if k % 2 else -1e-15) * (k % 4 < 2)
    # far outside, and 0.5 µm outside (dolfinx 0.9 alone would "find" these: its tolerance is 1 µm)
    far = np.array([[2e-3, 2e-3, 7e-3], [-1e-3, 2e-3, 3e-3], [2e-3, 2e-3, 6e-3 + 5e-7], [-5e-7, 1e-3, 3e-3]])
    pts = np.vstack([vertices, faces, far])
    values = evaluate(f, pts, comm)[:, 0]
    exact = linear(pts.T)
    inside = slice(0, len(vertices) + len(faces))
    assert np.all(np.isfinite(values[inside]))
    assert np.abs(values[inside] - exact[inside]).max() <= 1e-12 * np.abs(exact).max()
    assert np.all(np.isnan(values[-len(far):]))
