#!/usr/bin/env bash
# bench/clean_debian.sh — install the voom .deb on a clean Debian 12 and use it there.
#
#   sudo bench/clean_debian.sh [BUILD_DIR] [ROOT_DIR]
#
# Makes the packages (cpack -G DEB in BUILD_DIR, default build/), builds a minimal Debian 12
# (bookworm) root with debootstrap --variant=minbase in ROOT_DIR (default /tmp/voom_clean_debian;
# kept when present), installs voom_*.deb there with apt (its dependencies from the Debian
# mirror), then inside the chroot: voom --help, python3 -c "import voom", and a short synthetic
# run through synth, run, eval, export, render and compare. Fails on the first command that
# fails. Needs root (debootstrap, chroot) and the Debian mirror; not part of the tests.
set -euo pipefail
root_dir="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root_dir/build}"
chroot_dir="${2:-/tmp/voom_clean_debian}"
command -v debootstrap >/dev/null || { echo "clean_debian.sh: needs debootstrap (apt-get install debootstrap)" >&2; exit 1; }

(cd "$build" && cpack -G DEB >/dev/null)
deb="$(ls "$build"/voom_*_amd64.deb | head -1)"
[ -f "$deb" ] || { echo "clean_debian.sh: no voom_*.deb in $build" >&2; exit 1; }

if [ ! -x "$chroot_dir/usr/bin/apt-get" ]; then
  debootstrap --variant=minbase bookworm "$chroot_dir" http://deb.debian.org/debian >/dev/null
fi
cp /etc/resolv.conf "$chroot_dir/etc/resolv.conf"
cp "$deb" "$chroot_dir/tmp/"
mountpoint -q "$chroot_dir/proc" || mount --bind /proc "$chroot_dir/proc"
trap 'umount "$chroot_dir/proc" 2>/dev/null || true' EXIT

chroot "$chroot_dir" /bin/bash -c "apt-get update -q >/dev/null && apt-get install -y --no-install-recommends /tmp/$(basename "$deb") >/dev/null"
chroot "$chroot_dir" /bin/bash -euo pipefail -c '
  voom --help | head -1
  python3 -c "import voom; print(\"import voom:\", voom.__file__)"
  rm -rf /tmp/s /tmp/r /tmp/e
  voom synth --preset easy --frames 40 --out /tmp/s >/dev/null 2>&1
  voom run --sequence /tmp/s --out /tmp/r | tail -1
  voom eval --groundtruth /tmp/s/groundtruth.txt --estimate /tmp/r/trajectory.txt | grep absolute_translational_error.rmse
  voom export --map /tmp/r/map.voom --out /tmp/e >/dev/null
  voom render --map /tmp/r/map.voom --out /tmp/snapshot.png | tail -1
  voom compare /tmp/e/tsdf_mesh.ply /tmp/e/tsdf_mesh.ply --min-fscore 0.99 | tail -1
'
echo "clean_debian.sh: $(basename "$deb") installs and runs on a clean Debian 12"
