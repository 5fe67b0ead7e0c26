#!/usr/bin/env bash
# Acceptance: the chain of the TRSO runs (scripts/chain-trso.sh) still runs end
# to end on today's commands, at the smoke scale: corpora -> TRSO and its
# continuations -> two takeover rounds -> TRSOXT2's trials -> a third round
# trained twice (root seeds 0 and 1) -> the three runs' trials compared;
# a second call finds every stage done and runs none, a stage run again starts
# from nothing, and a folder of one scale refuses the other.
set -euo pipefail
clap=$1
out=$2
script="$(dirname "$0")/../scripts/chain-trso.sh"
rm -rf "$out"
CLAP=$clap bash "$script" --scale smoke --out "$out" > "$out.log" 2>&1 || { cat "$out.log"; exit 1; }
grep -q "^| all | [0-9]*/6 |" "$out/compare.txt" || { echo "compare.txt lacks the 6 trials' row"; cat "$out/compare.txt"; exit 1; }
for name in TRSOXT2 TRSOXT3 TRSOXT3B; do
  grep -q "^### $name\$" "$out/compare-trsoxt3.txt" || { echo "compare-trsoxt3.txt lacks $name"; cat "$out/compare-trsoxt3.txt"; exit 1; }
done
for f in train-trso train-trsox3 train-trsoxt train-trsoxt2 train-trsoxt3 train-trsoxt3b; do
  [ -s "$out/$f/checkpoint.pt" ] || { echo "no checkpoint in $out/$f"; exit 1; }
done
for f in train-trsoxt2 train-trsoxt3 train-trsoxt3b; do
  grep -q '"initialised_from"' "$out/$f/config.json" || { echo "$f was not initialised from the round before"; exit 1; }
done
grep -q '"seed": 1' "$out/train-trsoxt3b/config.json" || { echo "TRSOXT3B did not train on root seed 1"; exit 1; }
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
