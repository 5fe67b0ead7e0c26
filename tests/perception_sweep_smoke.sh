#!/usr/bin/env bash
# `clap perception-sweep`: the expert succeeds when it sees exactly and less
# often when it sees 30 mm off; the table, the plot and the config are written,
# and a bad size is refused by name.
set -euo pipefail
clap=$1
out=$2
rm -rf "$out"
"$clap" perception-sweep --tasks P1 --errors 0,30 --trials 3 --seed 0 --out "$out" > "$out.log" 2>&1 ||
  { cat "$out.log"; exit 1; }
for f in sweep.csv sweep.png config.json; do [ -s "$out/$f" ] || { echo "no $f"; exit 1; }; done
exact=$(awk -F, '$1 == "P1" && $2 == "0" {print $4}' "$out/sweep.csv")
off=$(awk -F, '$1 == "P1" && $2 == "30" {print $4}' "$out/sweep.csv")
[ "$exact" = 3 ] || { echo "the exact expert succeeded $exact of 3"; cat "$out/sweep.csv"; exit 1; }
[ -n "$off" ] && [ "$off" -lt 3 ] || { echo "30 mm off, the expert still succeeded '$off' of 3"; exit 1; }
if "$clap" perception-sweep --errors 2,x --out "$out" > "$out.bad" 2>&1; then echo "accepted --errors 2,x"; exit 1; fi
grep -q "'x'" "$out.bad" || { echo "the refusal does not name the bad size"; cat "$out.bad"; exit 1; }
echo "perception-sweep: ok"
