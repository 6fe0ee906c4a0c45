#!/bin/bash
# Build a minimal Debian root with debootstrap and run femcell's Dockerfile steps inside it.
#   docker/debian-root.sh build RELEASE ROOT    debootstrap once (minbase, as the debian image)
#   docker/debian-root.sh test RELEASE ROOT     fresh clone of HEAD in ROOT/femcell, the
#                                               Dockerfile's steps, the test suite, make demo
#   docker/debian-root.sh setup RELEASE ROOT    the same without the test suite and demo
#   docker/debian-root.sh run ROOT CMD...       run CMD inside ROOT (e.g. bash -c 'cd /femcell
#                                               && make test-slow')
# Needs root and the debootstrap package. The root is kept (cached): a second `test` reuses its
# installed Debian packages; remove ROOT for a root that is new in every respect.
set -euo pipefail
MIRROR=${DEBIAN_MIRROR:-http://deb.debian.org/debian}
SECURITY=${DEBIAN_SECURITY_MIRROR:-http://deb.debian.org/debian-security}
HERE=$(cd "$(dirname "$0")" && pwd)
REPO=$(cd "$HERE/.." && pwd)

build_root() {
  local release=$1 root=$2
  if [ -f "$root/.debootstrap-done" ]; then echo "root $root exists"; return; fi
  command -v debootstrap >/dev/null || {
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap; }
  rm -rf "$root"; mkdir -p "$root"
  debootstrap --variant=minbase "$release" "$root" "$MIRROR"
  # the same sources as Debian's container image: the release, its updates and security
  cat > "$root/etc/apt/sources.list" <<SRC
deb $MIRROR $release main
deb $MIRROR $release-updates main
deb $SECURITY $release-security main
SRC
  touch "$root/.debootstrap-done"
}

mounted=()
unmount_all() {
  local i
  for ((i=${#mounted[@]}-1; i>=0; i--)); do umount -l "${mounted[i]}" 2>/dev/null || true; done
  mounted=()
}
mount_into() {  # mount_into ROOT: /proc, /sys, /dev, /dev/pts, /dev/shm for apt, MPI and pytest
  local root=$1 d
  mount -t proc proc "$root/proc"; mounted+=("$root/proc")
  mount -t sysfs sysfs "$root/sys"; mounted+=("$root/sys")
  for d in dev dev/pts dev/shm; do
    mkdir -p "$root/$d"; mount --bind "/$d" "$root/$d"; mounted+=("$root/$d")
  done
}

test_root() {  # test_root RELEASE ROOT [setup]: with "setup", the Dockerfile's steps alone
  local release=$1 root=$2 only=${3:-} commit
  [ -f "$root/.debootstrap-done" ] || build_root "$release" "$root"
  commit=$(git -C "$REPO" rev-parse HEAD)
  rm -rf "$root/femcell"
  git clone -q --no-checkout "$(git -C "$REPO" rev-parse --path-format=absolute --git-common-dir)" \
    "$root/femcell"
  git -C "$root/femcell" checkout -q --detach "$commit"
  cp /etc/resolv.conf "$root/etc/resolv.conf"
  # pip inside the root trusts what the host trusts (a proxy's CA, if the host has one)
  cp /etc/ssl/certs/ca-certificates.crt "$root/etc/host-ca-bundle.crt"
  python3 "$HERE/dockerfile_steps.py" "$HERE/Dockerfile" --build-arg "DEBIAN_RELEASE=$release" \
    > "$root/femcell-steps.sh"
  [ "$only" = setup ] || cat >> "$root/femcell-steps.sh" <<'STEPS'
cd /femcell
elapsed() { awk -v a="$1" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.1f", b - a }'; }
status=0
echo "== test suite (PYTEST_ARGS: ${PYTEST_ARGS:-none})"; start=$EPOCHREALTIME
make test || { status=1; echo "== make test FAILED"; }
echo "== test suite wall time: $(elapsed "$start") s"
echo "== make demo"; start=$EPOCHREALTIME
make demo || { status=1; echo "== make demo FAILED"; }
echo "== make demo wall time: $(elapsed "$start") s"
exit $status
STEPS
  echo "== $release root $root, femcell $commit"
  in_root "$root" /bin/bash -euo pipefail /femcell-steps.sh
}

in_root() {  # in_root ROOT CMD...: run CMD in ROOT (mounted) with a clean environment
  local root=$1; shift
  trap unmount_all EXIT
  mount_into "$root"
  local status=0
  chroot "$root" /usr/bin/env -i HOME=/root TERM=dumb \
    PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    PIP_CERT=/etc/host-ca-bundle.crt REQUESTS_CA_BUNDLE=/etc/host-ca-bundle.crt \
    SSL_CERT_FILE=/etc/host-ca-bundle.crt GIT_SSL_CAINFO=/etc/host-ca-bundle.crt \
    PIP_DEFAULT_TIMEOUT=180 PYTEST_ARGS="${PYTEST_ARGS:-}" "$@" || status=$?
  unmount_all
  return $status
}

main() {
  case "${1:-}" in
    build) build_root "$2" "$3" ;;
    test) test_root "$2" "$3" ;;
    setup) test_root "$2" "$3" setup ;;
    run) local root=$2; shift 2; in_root "$root" "$@" ;;
    *) echo "usage: $0 build|setup|test RELEASE ROOT, or $0 run ROOT CMD..." >&2; return 2 ;;
  esac
}
# one line, parsed whole before it runs: editing this file during a run cannot derail it
main "$@"; exit $?
