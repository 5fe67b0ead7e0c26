#!/usr/bin/env bash
# Sets up the machine (Debian packages), builds everything and runs every test.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
ctest --test-dir "${CLAP_BUILD_DIR:-build}" --output-on-failure -j "$(nproc)"
