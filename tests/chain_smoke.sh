#!/usr/bin/env bash
# Acceptance: the documented chain behind run TRSOXT2 (scripts/chain-trsoxt2.sh)
# still runs end to end on today's commands, at the smoke scale: corpora ->
# TRSO and its continuations -> two takeover rounds -> trials -> comparison;
# a second call finds every stage done and runs none, a stage run again starts
# from nothing, and a folder of one scale refuses the other.
set -euo pipefail
clap=$1
out=$2
script="$(dirname "$0")/../scripts/chain-trsoxt2.sh"
rm -rf "$out"
CLAP=$clap bash "$script" --scale smoke --out "$out" > "$out.log" 2>&1 || { cat "$out.log"; exit 1; }
grep -q "^| all | [0-9]*/6 |" "$out/compare.txt" || { echo "compare.txt lacks the 6 trials' row"; cat "$out/compare.txt"; exit 1; }
for f in train-trso train-trsox3 train-trsoxt train-trsoxt2; do
  [ -s "$out/$f/checkpoint.pt" ] || { echo "no checkpoint in $out/$f"; exit 1; }
done
grep -q '"initialised_from"' "$out/train-trsoxt2/config.json" || { echo "TRSOXT2 was not initialised from TRSOXT"; exit 1; }
CLAP=$clap bash "$script" --scale smoke --out "$out" > "$out.again.log" 2>&1 || { cat "$out.again.log"; exit 1; }
if grep -q "^== .* ([0-9:]*)$" "$out.again.log"; then echo "the second call ran stages again"; cat "$out.again.log"; exit 1; fi
# A stage run again starts from nothing: the trials it wrote before are not counted twice.
rm "$out/.done/eval-seed0-P1" "$out/.done/compare"
CLAP=$clap bash "$script" --scale smoke --out "$out" > "$out.rerun.log" 2>&1 || { cat "$out.rerun.log"; exit 1; }
grep -q "^| all | [0-9]*/6 |" "$out/compare.txt" || { echo "a rerun stage counted its trials twice"; cat "$out/compare.txt"; exit 1; }
# The folder holds the smoke chain: the full one is refused there, not passed as done.
if CLAP=$clap bash "$script" --scale full --out "$out" > "$out.full.log" 2>&1; then
  echo "--scale full ran on a smoke chain's folder"; cat "$out.full.log"; exit 1
fi
grep -q "holds a chain at --scale smoke" "$out.full.log" || { cat "$out.full.log"; exit 1; }
echo "the chain ran end to end, resumed with nothing left to do, and reran a stage from nothing"
