"""The dolfinx versions fesed runs on (fesed/fem/compat.py): 0.5.x and 0.9.x, nothing else."""

import subprocess

from tests.test_cli import PY, clean_env

PRETEND = "import dolfinx; dolfinx.__version__ = {v!r}; import fesed.fem.compat as c; print('NEW', c.NEW)"


def test_other_dolfinx_versions_are_refused_at_import(rank0_only):
    for version, accepted in (("0.7.2", False), ("0.10.0", False), ("0.5.2", True), ("0.9.0", True)):
        p = subprocess.run([PY, "-c", PRETEND.format(v=version)], capture_output=True, text=True, env=clean_env(),
                           timeout=120)
        if accepted:
            assert p.returncode == 0 and p.stdout.strip() == f"NEW {version.startswith('0.9')}", p.stderr
        else:
            assert p.returncode != 0
            assert (f"ImportError: fesed runs on dolfinx 0.5.x (Debian 12) and 0.9.x (Debian 13); this is dolfinx "
                    f"{version}") in p.stderr
