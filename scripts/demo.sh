#!/usr/bin/env bash
# Sets up the machine, builds, and runs the main job on shipped defaults.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
exec ./build/clap demo "$@"
