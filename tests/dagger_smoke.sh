#!/usr/bin/env bash
# Acceptance: `clap dagger --preset smoke` runs a whole takeover round end to
# end (takeovers led by a checkpoint -> fine-tuning on the base corpus plus
# them -> set-down probes, cup and slot moved -> closed-loop trials -> report), the training data
# counts each takeover twice, and a second run resumes: every stage is found
# done and skipped; the recipe's flags override the preset.
set -euo pipefail
clap=$1
out=$2
rm -rf "$out"
mkdir -p "$out"
"$clap" collect --preset smoke --out "$out/base" > "$out/collect.log" 2>&1 || { cat "$out/collect.log"; exit 1; }
"$clap" train --data "$out/base" --preset smoke --out "$out/lead" > "$out/train.log" 2>&1 || { cat "$out/train.log"; exit 1; }
d="$out/dagger"
"$clap" dagger --preset smoke --lead "$out/lead" --base-data "$out/base" --out "$d" > "$out/dagger.log" 2>&1 \
  || { cat "$out/dagger.log"; exit 1; }
for f in report.md report.json config.json round-1/model/checkpoint.pt round-1/probe/P1/summary.json \
         round-1/probe-slot/P1/summary.json \
         round-1/eval/seed0/P1/summary.json round-1/eval/seed0/P1/trials.jsonl; do
  [ -s "$d/$f" ] || { echo "missing $d/$f"; cat "$out/dagger.log"; exit 1; }
done
grep -q "^| 1 | P1 |" "$d/report.md" || { echo "report.md lacks round 1's P1 row"; cat "$d/report.md"; exit 1; }
# Every base training episode once, every takeover twice (the preset's links).
base=$(find "$out/base" -name '*.hdf5' -not -path '*/raw/*' | wc -l)
takes=$(find "$d/round-1/takeovers" -name '*.hdf5' | wc -l)
links=$(find "$d/round-1/data" -name '*.hdf5' | wc -l)
[ "$takes" -ge 1 ] || { echo "no takeover was written"; cat "$out/dagger.log"; exit 1; }
[ "$links" -eq $((base + 2 * takes)) ] || { echo "expected $base + 2 x $takes links, got $links"; exit 1; }
# Resume: nothing left to do.
"$clap" dagger --preset smoke --lead "$out/lead" --base-data "$out/base" --out "$d" > "$out/dagger2.log" 2>&1
grep -q "^0 stage(s) run" "$out/dagger2.log" || { echo "second run re-ran stages"; cat "$out/dagger2.log"; exit 1; }
# The recipe's flags override the preset: the stages they change run again,
# and the round's configuration says what it ran with.
"$clap" dagger --preset smoke --lead "$out/lead" --base-data "$out/base" --out "$d" --takeover-links 3 --lr 2e-3 \
  --bf16 --lead-executed-steps 25 --lead-release-steps 0 > "$out/dagger3.log" 2>&1 || { cat "$out/dagger3.log"; exit 1; }
takes=$(find "$d/round-1/takeovers" -name '*.hdf5' | wc -l)
links=$(find "$d/round-1/data" -name '*.hdf5' | wc -l)
[ "$links" -eq $((base + 3 * takes)) ] || { echo "--takeover-links 3: expected $base + 3 x $takes links, got $links"; exit 1; }
for kv in '"takeover_links": 3' '"lr": 0.002' '"fp32": false' '"lead_executed_steps": 25' '"lead_release_steps": 0'; do
  grep -q "$kv" "$d/config.json" || { echo "config.json lacks $kv"; cat "$d/config.json"; exit 1; }
done
if grep -q "^0 stage(s) run" "$out/dagger3.log"; then echo "changed flags re-ran nothing"; exit 1; fi
# A bad lead is refused before anything runs.
if "$clap" dagger --preset smoke --lead "$out/nothing" --base-data "$out/base" --out "$out/bad" > "$out/bad.log" 2>&1; then
  echo "a missing lead was accepted"; exit 1
fi
grep -q "lead" "$out/bad.log" || { echo "the refusal does not name the lead"; cat "$out/bad.log"; exit 1; }
echo "dagger smoke: ok"
