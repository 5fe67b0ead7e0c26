#!/usr/bin/env bash
# Acceptance: `clap train --resume` continues a run to the step count it was
# started with, not the preset's (a run started with --steps 12 under the smoke
# preset's 40 ends at 12); --steps given to the resume lengthens it.
set -euo pipefail
clap=$1
out=$2
rm -rf "$out"
mkdir -p "$out"
"$clap" collect --preset smoke --out "$out/data" > "$out/collect.log" 2>&1 || { cat "$out/collect.log"; exit 1; }
run() { "$clap" train --data "$out/data/train" --out "$out/run" "$@" > "$out/train.log" 2>&1 || { cat "$out/train.log"; exit 1; }; }
run --preset smoke --steps 12
grep -q "step 12," "$out/train.log" || { echo "the first run did not end at step 12"; cat "$out/train.log"; exit 1; }
run --resume
grep -q "step 12," "$out/train.log" || { echo "--resume went past the run's own 12 steps"; cat "$out/train.log"; exit 1; }
run --resume --steps 20
grep -q "step 20," "$out/train.log" || { echo "--resume --steps 20 did not train on to step 20"; cat "$out/train.log"; exit 1; }
echo "resume keeps the run's step count and --steps lengthens it"
