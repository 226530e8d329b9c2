"""The dolfinx versions fesed runs on (fesed/fem/compat.py): 0.5.x and 0.9.x, nothing else."""

import pytest

from tests.test_cli import PY, side_by_side

PRETEND = "import dolfinx; dolfinx.__version__ = {v!r}; import fesed.fem.compat as c; print('NEW', c.NEW)"


def test_other_dolfinx_versions_are_refused_at_import(rank0_only):
    cases = (("0.7.2", False), ("0.10.0", False), ("0.5.2", True), ("0.9.0", True))
    runs = side_by_side([[PY, "-c", PRETEND.format(v=version)] for version, _ in cases])     # 1 s each
    for (version, accepted), p in zip(cases, runs):
        if accepted:
            assert p.returncode == 0 and p.stdout.strip() == f"NEW {version.startswith('0.9')}", p.stderr
        else:
            assert p.returncode != 0
            assert (f"ImportError: fesed runs on dolfinx 0.5.x (Debian 12) and 0.9.x (Debian 13); this is dolfinx "
                    f"{version}") in p.stderr


def test_forms_are_compiled_once_each_spread_over_the_ranks(comm, monkeypatch):
    """compat.forms: each new form is compiled by one rank only (its share), and ``fem.form``
    then finds it in the cache on every rank; the forms integrate what they say."""
    import time

    import ffcx.codegeneration.jit as ffcx_jit
    import ufl
    from dolfinx import fem, mesh as dmesh

    from fesed.fem.compat import forms

    compiled = []
    real = ffcx_jit._compile_objects

    def counted(*args, **kwargs):
        compiled.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(ffcx_jit, "_compile_objects", counted)
    salt = comm.bcast(time.time_ns() % 10**9 / 10**9 if comm.Get_rank() == 0 else None)   # forms no cache holds
    m = dmesh.create_unit_cube(comm, 2, 2, 2)
    x = ufl.SpatialCoordinate(m)
    made = forms(comm, {k: (k + salt) * x[0] ** k * ufl.dx(domain=m) for k in range(4)} | {"none": None})
    assert made["none"] is None
    for k in range(4):
        assert comm.allreduce(fem.assemble_scalar(made[k])) == pytest.approx((k + salt) / (k + 1), rel=1e-12)
    assert comm.allreduce(len(compiled)) == 4                     # not 4 by rank 0 after 4 by the others
    assert len(compiled) == 4 // comm.Get_size()
