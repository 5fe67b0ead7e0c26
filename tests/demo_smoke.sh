#!/usr/bin/env bash
# Acceptance: `clap demo` with the shipped checkpoint writes a video, a
# contact trace and a result table (one short trial, to keep CI fast).
set -euo pipefail
clap=$1
out=$2
rm -rf "$out"
"$clap" demo --tasks P1 --trials 1 --out "$out" > "$out.log" 2>&1 || { cat "$out.log"; exit 1; }
ls "$out"/trial_*.mp4 > /dev/null || { echo "no video"; exit 1; }
ls "$out"/trace_*.png > /dev/null || { echo "no contact trace"; exit 1; }
grep -q "^| P1 | 0 |" "$out/results.md" || { echo "no result row"; cat "$out/results.md"; exit 1; }
echo "demo: ok"
