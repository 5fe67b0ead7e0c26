#!/usr/bin/env bash
# Installs every Debian package CLAP needs. Idempotent and non-interactive:
# packages already present are skipped, so a second run costs seconds.
set -euo pipefail

PACKAGES=(
  # toolchain and test frameworks
  build-essential cmake ninja-build pkg-config git ccache clang libclang-rt-14-dev clang-format
  libgtest-dev libgmock-dev libbenchmark-dev libcli11-dev nlohmann-json3-dev
  # pressure board firmware: build with avr-gcc, run under simavr, flash with avrdude
  gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev avrdude arduino-core-avr
  # simulation and rendering
  libmujoco-dev libqhull-dev libmujoco-samples libegl-dev libegl-mesa0 libgl-dev libosmesa6-dev
  libpng-dev libavcodec-dev libavformat-dev libswscale-dev libavutil-dev
  # learning and data
  libtorch-dev libopenblas0-openmp libhdf5-dev
  # openpi bridge interop test: a Python websocket server with msgpack + numpy arrays
  python3-msgpack python3-websockets python3-numpy
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages present"
  exit 0
fi

SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
echo "setup: installing ${#missing[@]} packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
# libtorch must use the OpenMP OpenBLAS, not the reference BLAS (20x slower training).
if [ -x /usr/sbin/update-alternatives ]; then
  for alt in libblas.so.3-x86_64-linux-gnu liblapack.so.3-x86_64-linux-gnu; do
    target=$(update-alternatives --list "$alt" 2>/dev/null | grep openblas-openmp | head -1 || true)
    [ -n "$target" ] && $SUDO update-alternatives --set "$alt" "$target" >/dev/null || true
  done
fi
echo "setup: done"
