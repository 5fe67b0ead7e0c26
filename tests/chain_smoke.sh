#!/usr/bin/env bash
# Acceptance: the documented chain behind run TRSOXT2 (scripts/chain-trsoxt2.sh)
# still runs end to end on today's commands, at the smoke scale: corpora ->
# TRSO and its continuations -> two takeover rounds -> trials -> comparison;
# and a second call finds every stage done and runs none.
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
echo "the chain ran end to end and resumed with nothing left to do"
