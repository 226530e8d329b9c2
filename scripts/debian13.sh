#!/usr/bin/env bash
# Run a command inside a Debian 13 (trixie: dolfinx 0.9) root, with this checkout bind-mounted
# at /fesed, on a Debian 12 machine. Needs root (debootstrap, mount, chroot).
#
#   bash scripts/debian13.sh                          # the README's test command inside the root
#   bash scripts/debian13.sh bash scripts/test.sh -k vans
#   bash scripts/debian13.sh .venv13/bin/python -m fesed run cases/sps_water.toml
#
# The root is built once with `debootstrap --variant=minbase trixie` (Debian's package, from the
# mirror this machine's apt sources name) into $FESED_DEBIAN13_ROOT (default
# /var/cache/fesed/debian13, outside the clone) and reused when complete. fesed's Debian
# packages are installed by scripts/setup.sh, run inside the root; its venv is the checkout's
# .venv13 (FESED_VENV), so that the host's .venv (Debian 12, Python 3.11) is left alone.
# /proc, /sys, /dev and /dev/shm are mounted so that Open MPI runs on 2 ranks inside; everything
# mounted is unmounted on exit, also when the command fails.
# FESED_DEBIAN13_FRESH_CACHE=1 gives the command empty JIT caches (ffcx, numba), as .ci/run does.
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
root=${FESED_DEBIAN13_ROOT:-/var/cache/fesed/debian13}
suite=trixie
stamp="$root/.fesed-debootstrap-complete"

[ "$(id -u)" -eq 0 ] || { echo "debian13: needs root (debootstrap, mount, chroot)"; exit 1; }
(($#)) || set -- bash -c "bash scripts/setup.sh && bash scripts/test.sh"

mirror() {  # the first Debian mirror that this machine's apt sources name
  local uri
  uri=$(grep -hE '^(URIs:|deb )' /etc/apt/sources.list.d/*.sources /etc/apt/sources.list 2>/dev/null \
        | grep -v security | grep -oE 'https?://[^ ]+' | head -n 1 || true)
  echo "${uri:-http://deb.debian.org/debian}"
}

mounted=()
cleanup() {  # unmount in reverse order; lazily if something still holds a mount
  local i
  for ((i = ${#mounted[@]} - 1; i >= 0; i--)); do
    umount -R "${mounted[i]}" 2>/dev/null || umount -R -l "${mounted[i]}" || true
  done
  mounted=()
}
trap cleanup EXIT
trap 'exit 130' INT TERM
mnt() {  # mnt TARGET MOUNT-ARGS...: mount and remember it for the cleanup
  local target=$1; shift
  mkdir -p "$target"
  mount "$@" "$target"
  mounted+=("$target")
}

if [ ! -f "$stamp" ]; then
  if findmnt -rno TARGET | grep -q "^$root/"; then
    echo "debian13: something is still mounted under $root; unmount it first"; exit 1
  fi
  command -v debootstrap >/dev/null || {
    echo "debian13: installing debootstrap"
    apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends debootstrap
  }
  echo "debian13: building a minimal $suite root in $root (about a minute)"
  rm -rf "$root"
  mkdir -p "$root"
  debootstrap --variant=minbase "$suite" "$root" "$(mirror)" > "$root.debootstrap.log" 2>&1 \
    || { tail -n 20 "$root.debootstrap.log"; echo "debian13: debootstrap failed (log: $root.debootstrap.log)"; exit 1; }
  date -u +%FT%TZ > "$stamp"
fi

cp -L /etc/resolv.conf "$root/etc/resolv.conf"   # apt and pip inside reach the registries,
mkdir -p "$root/etc/fesed-host"                   # trusting the certificates this machine trusts
cp -L /etc/ssl/certs/ca-certificates.crt "$root/etc/fesed-host/ca-certificates.crt"
mnt "$root/proc" -t proc proc
mnt "$root/sys" --rbind /sys --make-rslave
mnt "$root/dev" --rbind /dev --make-rslave
mnt "$root/dev/shm" -t tmpfs -o mode=1777 tmpfs
mnt "$root/fesed" --bind "$repo"

cache=/var/cache/fesed-jit
if [ "${FESED_DEBIAN13_FRESH_CACHE:-0}" = 1 ]; then
  cache=$(mktemp -d "$root/tmp/jit.XXXXXX"); cache=${cache#"$root"}
fi
set +e
chroot "$root" /usr/bin/env -i \
  HOME=/root PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin LANG=C.UTF-8 TERM=dumb \
  SSL_CERT_FILE=/etc/fesed-host/ca-certificates.crt PIP_CERT=/etc/fesed-host/ca-certificates.crt \
  FESED_VENV=.venv13 XDG_CACHE_HOME="$cache" NUMBA_CACHE_DIR="$cache/numba" \
  ${FESED_TEST_TIMEOUT:+FESED_TEST_TIMEOUT=$FESED_TEST_TIMEOUT} \
  bash -c 'cd /fesed && exec "$@"' debian13 "$@"
rc=$?
set -e
[ "${FESED_DEBIAN13_FRESH_CACHE:-0}" = 1 ] && rm -rf "${root:?}$cache"
exit $rc
