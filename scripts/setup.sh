#!/usr/bin/env bash
# Set up fesed on Debian 12 (dolfinx 0.5.2) or Debian 13 (dolfinx 0.9.0): Debian's numerical
# stack, a venv that sees it, an editable install of fesed, and the linter (ruff). Idempotent: a
# second run only checks and returns within seconds.
#
#   bash scripts/setup.sh            # from the repository root (any folder works)
# FESED_VENV names the venv (default .venv; scripts/debian13.sh uses .venv13).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
venv=${FESED_VENV:-.venv}

debian=$(cut -d. -f1 /etc/debian_version 2>/dev/null || echo unknown)
case "$debian" in
  12|13) ;;
  *) echo "setup: warning: Debian 12 or 13 expected, /etc/debian_version says '$(cat /etc/debian_version 2>/dev/null)'" ;;
esac

# The Debian packages fesed uses (dolfinx and friends live under /usr/bin/python3 only).
packages=(
  python3-dolfinx-real python3-dolfinx-mpc python3-petsc4py python3-mpi4py
  python3-numba python3-gmsh python3-meshio python3-h5py python3-scipy
  python3-matplotlib python3-pytest python3-hypothesis python3-venv python3-setuptools python3-pip
  python3-paraview
  openmpi-bin
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing Debian packages: ${missing[*]}"
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -q
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# A venv on the system interpreter, so the Debian packages stay visible.
if [ ! -x "$venv"/bin/python ] || ! "$venv"/bin/python -c "import dolfinx" >/dev/null 2>&1; then
  echo "setup: creating $venv from /usr/bin/python3 (--system-site-packages)"
  rm -rf "$venv"
  /usr/bin/python3 -m venv --system-site-packages "$venv"
fi

# Editable install; redone only when pyproject.toml changes. No build isolation: the build
# uses Debian's setuptools, so nothing is downloaded.
stamp="$venv"/.fesed-installed
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ] || ! "$venv"/bin/python -c "import fesed" >/dev/null 2>&1; then
  echo "setup: installing fesed (editable) into $venv"
  "$venv"/bin/python -m pip install -q --no-deps --no-build-isolation --no-index -e . \
    || "$venv"/bin/python -m pip install -q --no-deps --no-build-isolation -e .
  echo "$want" > "$stamp"
fi
# The linter the test command runs (Debian 12 packages none): ruff from PyPI into the venv.
if [ ! -x "$venv"/bin/ruff ]; then
  echo "setup: installing ruff into $venv"
  "$venv"/bin/python -m pip install -q "ruff>=0.4,<1"
fi
echo "setup: ready ($("$venv"/bin/python -c 'import fesed; print("fesed", fesed.__version__)'))"
