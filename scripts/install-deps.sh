#!/usr/bin/env bash
# Installs every Debian package voom's build, tests, demo and benchmarks need.
# Idempotent and quiet: packages already present are skipped by apt.
set -euo pipefail

# The sanitizer runtimes of .ci/run's ASan+UBSan build and bench/tsan.sh (libasan8,
# libubsan1, liblsan0, libtsan2) come with build-essential's g++-12 (hard dependencies
# of libgcc-12-dev); no extra package is needed for them.
PACKAGES=(
  build-essential cmake pkg-config git ca-certificates
  libeigen3-dev libopencv-dev libceres-dev libdeflate-dev zlib1g-dev
  libpcl-dev libflann-dev liblz4-dev liboctomap-dev octomap-tools libopen3d-dev
  libegl-dev libgl-dev libopengl-dev libegl-mesa0 libgl1-mesa-dri libgbm1
  nlohmann-json3-dev libcli11-dev libspdlog-dev libfmt-dev
  libgtest-dev libgmock-dev libcereal-dev
  python3 time parallel
  pybind11-dev python3-dev python3-numpy python3-pytest
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}"
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "install-deps: done"
