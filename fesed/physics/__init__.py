"""Physics kernels: drag laws, body forces, dimensionless numbers. No MPI in here."""
