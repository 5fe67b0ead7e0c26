#!/usr/bin/env bash
# Configures and builds CLAP into ./build (Release-with-debug-info, Ninja).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${CLAP_BUILD_DIR:-build}
JOBS=${CLAP_JOBS:-$(nproc)}
[ -f "$BUILD_DIR/build.ninja" ] || cmake -S . -B "$BUILD_DIR" -G Ninja "$@"
cmake --build "$BUILD_DIR" -j "$JOBS"
