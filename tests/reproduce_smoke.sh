#!/usr/bin/env bash
# Acceptance: `clap reproduce --preset smoke` runs the whole study end to end
# (collect -> train every variant -> evaluate -> report), and a second run
# resumes: every stage is found done and skipped.
set -euo pipefail
clap=$1
out=$2
rm -rf "$out"
"$clap" reproduce --preset smoke --out "$out" > "$out.log" 2>&1 || { cat "$out.log"; exit 1; }
for f in report.md config.json trials.jsonl table1.csv table2.csv table1.tex table2.tex; do
  [ -s "$out/$f" ] || { echo "missing $out/$f"; exit 1; }
done
# One multi-task trial per Table II variant (smoke: P1, mono, 1 trial).
n=$(wc -l < "$out/trials.jsonl")
[ "$n" -eq 6 ] || { echo "expected 6 trials, got $n"; exit 1; }
for v in full no-interrupt no-fusion no-feedback no-patches no-all; do
  grep -q "^| $v |" "$out/report.md" || { echo "Table II lacks $v"; exit 1; }
  grep -q "\"method\":\"$v\"" "$out/trials.jsonl" || { echo "no trial of $v"; exit 1; }
done
ls "$out"/models/*/checkpoint.pt > /dev/null
# Resume: nothing left to do.
"$clap" reproduce --preset smoke --out "$out" > "$out.log2" 2>&1
grep -q "0 stage(s) run" "$out.log2" || { echo "second run re-ran stages"; cat "$out.log2"; exit 1; }
echo "reproduce smoke: ok"
