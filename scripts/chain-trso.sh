#!/usr/bin/env bash
# Runs the diagnostic chain of the TRSO runs (docs/results.md, from "Set-downs onto a block that
# stands off its slot") from nothing: the corpora, run TRSO trained from scratch, three
# continuations (TRSOX-TRSOX3), and DAgger rounds, each led by the run before it:
#   round 1  pick takeovers led by TRSOX3                  -> TRSOXT
#   round 2  placement and pick takeovers led by TRSOXT    -> TRSOXT2, its 120 protocol trials
#   round 3  placement takeovers led by TRSOXT2, P4 first  -> TRSOXT3 and TRSOXT3B (the same
#            recipe, root seed 1), the 120 trials of each, compared with TRSOXT2's
# Every command of rounds 1 and 2 is the one docs/results.md gives for that run; only the
# folders are under OUT. `--until compare` stops at TRSOXT2's comparison.
#
# These runs read the simulator's true object positions (--true-object-positions
# --true-object-offsets): they are diagnostics, not results a real arm could give.
#
#   scripts/chain-trso.sh [--out DIR] [--scale full|smoke] [--until STAGE] [--list]
#
# --scale full   the documented counts and steps: about 5 hours to TRSOXT2 and 1.5 more for
#                round 3 on 2 cores, 18 GB peak
# --scale smoke  the same commands with tiny counts and a few steps: the chain's
#                plumbing in minutes (its numbers mean nothing)
# --until STAGE  stop after STAGE (see --list; a stage run beside it finishes too)
#
# OUT and CLAP, when relative, are taken from the repository's root; neither may hold spaces or
# glob characters (the stages pass them through bash -c).
#
# Each stage leaves OUT/.done/STAGE when it succeeds and its output in OUT/logs/STAGE.log; a
# second call skips finished stages. A stage killed halfway is run again from its start, except
# a training, which continues from its last checkpoint (clap train --resume).
set -euo pipefail
SELF=$(cd "$(dirname "$0")" && pwd)/$(basename "$0")
cd "$(dirname "$SELF")/.."

OUT=out/chain-trso
SCALE=full
UNTIL=""
LIST=0
while [ $# -gt 0 ]; do
  case "$1" in
    --out) OUT=$2; shift 2 ;;
    --scale) SCALE=$2; shift 2 ;;
    --until) UNTIL=$2; shift 2 ;;
    --list) LIST=1; shift ;;
    -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$SELF"; exit 0 ;;
    *) echo "chain-trso: unknown argument '$1' (--out, --scale, --until, --list)" >&2; exit 2 ;;
  esac
done
CLAP=${CLAP:-build/clap}
for path in "$OUT" "$CLAP"; do
  case "$path" in
    *[[:space:]\*\?\[\]\'\"\$\;\&\|\(\)\<\>]*)
      echo "chain-trso: '$path' holds a space or a shell character; give a plain path" >&2
      exit 2 ;;
  esac
done
if [ -n "$UNTIL" ] && ! bash "$SELF" --list | grep -qx -- "$UNTIL"; then
  echo "chain-trso: --until '$UNTIL' is no stage; --list gives them" >&2
  exit 2
fi
if [ "$LIST" = 0 ] && [ ! -x "$CLAP" ]; then
  echo "chain-trso: no clap at '$CLAP'; build first (scripts/build.sh) or set CLAP" >&2
  exit 2
fi

# n FULL SMOKE: a count at this scale.
case "$SCALE" in
  full)
    n() { echo "$1"; }
    TRAIN="--preset paper"
    STEPS=10000
    TRIALS=20
    ;;
  smoke)
    n() { echo "$2"; }
    TRAIN="--preset quick --pretrain-steps 20 --batch 8"
    STEPS=20
    TRIALS=1
    ;;
  *) echo "chain-trso: --scale is full or smoke, not '$SCALE'" >&2; exit 2 ;;
esac

if [ "$LIST" = 0 ]; then
  mkdir -p "$OUT/.done" "$OUT/logs"
  # A folder holds one scale's chain: its markers must not pass for the other's.
  if [ -f "$OUT/.done/scale" ] && [ "$(cat "$OUT/.done/scale")" != "$SCALE" ]; then
    echo "chain-trso: $OUT holds a chain at --scale $(cat "$OUT/.done/scale"); give another --out" >&2
    exit 2
  fi
  echo "$SCALE" > "$OUT/.done/scale"
  # Stopped (Ctrl-C, SIGTERM): the stages running beside one another stop too.
  trap 'trap - INT TERM; echo "chain-trso: stopped; a second call goes on from the last finished stage" >&2; kill 0' \
    INT TERM
fi
# stage NAME COMMAND...: runs COMMAND once, logged, unless NAME is done.
stage() {
  local name=$1; shift
  if [ "$LIST" = 1 ]; then echo "$name"; return 0; fi
  if [ -f "$OUT/.done/$name" ]; then
    echo "== $name: done before"
  else
    echo "== $name ($(date -u +%H:%M:%S))"
    if ! "$@" > "$OUT/logs/$name.log" 2>&1; then
      echo "chain-trso: stage $name failed; its log: $OUT/logs/$name.log" >&2
      tail -n 20 "$OUT/logs/$name.log" >&2
      exit 1
    fi
    touch "$OUT/.done/$name"
  fi
  if [ "$name" = "$UNTIL" ]; then echo "== stopped after $name (--until)"; exit 0; fi
}
# pair NAME1 "CMD1" NAME2 "CMD2": two one-core stages side by side, as the runs were collected.
pair() {
  if [ "$LIST" = 1 ] || [ -f "$OUT/.done/$1" ] || [ -f "$OUT/.done/$3" ]; then
    stage "$1" bash -c "$2"
    stage "$3" bash -c "$4"
    return
  fi
  stage "$1" bash -c "$2" &
  local first=$!
  stage "$3" bash -c "$4" &
  local second=$!
  local rc=0
  wait "$first" || rc=1
  wait "$second" || rc=1
  [ "$rc" = 0 ] || exit 1
  if [ "$1" = "$UNTIL" ] || [ "$3" = "$UNTIL" ]; then echo "== stopped after $1, $3 (--until)"; exit 0; fi
}
# collect DIR ARGS...: a fresh recording into DIR (a half-written one is removed first).
collect() {
  local dir=$1; shift
  rm -rf "$dir"
  "$CLAP" collect "$@" --out "$dir"
}
# evaluate DIR ARGS...: fresh trials into DIR (clap eval appends to a trials.jsonl left there).
evaluate() {
  local dir=$1; shift
  rm -rf "$dir"
  "$CLAP" eval "$@" --out "$dir"
}
# train OUT ARGS...: a training into OUT, continued from its checkpoint when one was left.
train() {
  local dir=$1; shift
  if [ -f "$dir/checkpoint.pt" ]; then
    "$CLAP" train --out "$dir" --resume --threads 2 --data "$DATA" --validation "$OUT/heldout-fovea/P1"
  else
    rm -rf "$dir"
    "$CLAP" train --out "$dir" --threads 2 --data "$DATA" --validation "$OUT/heldout-fovea/P1" "$@"
  fi
}
# mix OUT SOURCES...: a fresh mixture of links (clap data mix). At the smoke scale a lead
# trained for a few steps seldom holds a block at a placement handover, so a source that
# recorded nothing is left out there, said; at full scale it stops the chain (clap data mix).
mix() {
  local dir=$1; shift
  local sources=() s
  for s in "$@"; do
    if [ "$SCALE" = smoke ] && [ -d "${s%:*}" ] && ! find "${s%:*}" -name '*.hdf5' -print -quit | grep -q .; then
      echo "smoke scale: ${s%:*} recorded no episodes; left out of the mixture"
      continue
    fi
    sources+=("$s")
  done
  rm -rf "$dir"
  "$CLAP" data mix --out "$dir" "${sources[@]}"
}
export -f collect evaluate
export CLAP OUT SCALE

# --- The corpora of run TRSO ("Set-downs onto a block that stands off its slot") ------------------
P4L=$OUT/corpus-p4-left
SP2=$OUT/corpus-place-correction-sp2
SO=$OUT/corpus-support-off
CORR="--patches --picks 0 --placements 0 --correction-offsets 3,20 --colours mono"
[ "$SCALE" = full ] && PAPER=paper || PAPER=smoke
# The paper corpus (about 28 min on a core; the chain keeps its P1 and P2 shares) beside the
# held-out P1 scenes, P4's demonstrations recorded again on the left-first draw, and the P1 and
# P2 placement corrections.
pair paper-corpus "rm -rf $OUT/corpus-paper-fovea && \
       $CLAP collect --preset $PAPER --out $OUT/corpus-paper-fovea --seed 0 --fovea-zoom 4" \
     demos "collect $OUT/heldout-fovea/P1 --task P1 --direction reverse --episodes $(n 10 2) --colours mono --seed 99 \
              --fovea-zoom 4 && \
            collect $P4L/demos/reverse-mono --task P4 --direction reverse --episodes $(n 63 1) --colours mono \
              --seed 7315628286293381454 && \
            collect $P4L/demos/reverse-poly --task P4 --direction reverse --episodes $(n 62 1) --colours poly \
              --seed 12293265829593212783 && \
            collect $P4L/demos/patches --task P4 --patches --picks $(n 16 1) --placements $(n 22 1) --colours poly \
              --seed 1067586487706787303 && \
            collect $SP2/P1 --task P1 $CORR --place-corrections $(n 200 2) --seed 21 && \
            collect $SP2/P2 --task P2 $CORR --place-corrections $(n 400 2) --seed 21"
pair p4-corr-a "collect $P4L/corr/a --task P4 $CORR --place-corrections $(n 500 2) --seed 21" \
     p4-corr-b-support-off-P2 "collect $P4L/corr/b --task P4 $CORR --place-corrections $(n 300 2) --seed 22 && \
       collect $SO/P2a --task P2 $CORR --place-corrections $(n 200 2) --support-offsets 5,15 --seed 31 && \
       collect $SO/P2b --task P2 $CORR --place-corrections $(n 200 2) --support-offsets 5,15 --seed 32"
pair support-off-P4a "collect $SO/P4a --task P4 $CORR --place-corrections $(n 200 2) --support-offsets 5,15 --seed 33" \
     support-off-P4b "collect $SO/P4b --task P4 $CORR --place-corrections $(n 200 2) --support-offsets 5,15 --seed 34"
stage mix-so mix "$OUT/data-so" "$OUT/corpus-paper-fovea/train" --exclude 'P4_*' --exclude 'patches/P4_place_002*' \
  "$P4L/demos" "$SP2/P1:3" "$SP2/P2:3" "$P4L/corr:3" "$SO:3"

# --- TRSO from scratch, then TRSOX, TRSOX2, TRSOX3 (10,000 steps more each) ---------------------
DATA=$OUT/data-so
stage train-trso train "$OUT/train-trso" $TRAIN --lr 6e-4 --object-tokens 4 --object-yaw 1 --object-turn 1 \
  --true-object-positions --true-object-offsets --steps "$STEPS"
prev=$OUT/train-trso
for run in trsox trsox2 trsox3; do
  stage "train-$run" train "$OUT/train-$run" $TRAIN --lr 3e-4 --init-from "$prev" --steps "$STEPS"
  prev=$OUT/train-$run
done

# --- Round 1: pick takeovers led by TRSOX3 -> TRSOXT ---------------------------------------------
TK=$OUT/corpus-takeover-sox3
LEAD="--patches --picks 0 --placements 0 --colours mono --lead-policy $OUT/train-trsox3"
LATER="--takeover-block 0 --expert-builds-before"
pair takeover-sox3-P1 "collect $TK/P1 --task P1 $LEAD --takeovers $(n 600 2) --seed 61" \
     takeover-sox3-P2 "collect $TK/P2 --task P2 $LEAD --takeovers $(n 450 2) --seed 62 && \
                       collect $TK/P2-later --task P2 $LEAD --takeovers $(n 150 2) $LATER --seed 64"
pair takeover-sox3-P4 "collect $TK/P4 --task P4 $LEAD --takeovers $(n 450 2) --seed 63" \
     takeover-sox3-P4-later "collect $TK/P4-later --task P4 $LEAD --takeovers $(n 150 2) $LATER --seed 65"
stage mix-sotk mix "$OUT/data-sotk" "$OUT/data-so" "$TK:2"
DATA=$OUT/data-sotk
stage train-trsoxt train "$OUT/train-trsoxt" $TRAIN --lr 3e-4 --init-from "$OUT/train-trsox3" --steps "$STEPS"

# --- Round 2: placement and pick takeovers led by TRSOXT -> TRSOXT2 ------------------------------
# The documented P4 placement collection was stopped at 20 min: 338 is what it had written.
TK2=$OUT/corpus-takeover-soxt
LEAD="--patches --picks 0 --placements 0 --colours mono --lead-policy $OUT/train-trsoxt"
pair takeover-soxt-place-P1 "collect $TK2/place-P1 --task P1 $LEAD --lead-seconds 20 --place-takeovers $(n 400 2) \
       --seed 71" \
     takeover-soxt-place-P2 "collect $TK2/place-P2 --task P2 $LEAD --lead-seconds 20 --place-takeovers $(n 400 2) \
       $LATER --seed 72"
pair takeover-soxt-place-P4 "collect $TK2/place-P4 --task P4 $LEAD --lead-seconds 20 --place-takeovers $(n 338 2) \
       $LATER --seed 73" \
     takeover-soxt-pick "collect $TK2/pick-P2 --task P2 $LEAD --takeovers $(n 150 2) $LATER --seed 74 && \
       collect $TK2/pick-P4 --task P4 $LEAD --takeovers $(n 150 2) $LATER --seed 75"
stage mix-sotk2 mix "$OUT/data-sotk2" "$OUT/data-sotk" "$TK2/place-P1:3" "$TK2/place-P2:3" \
  "$TK2/place-P4:3" "$TK2/pick-P2:2" "$TK2/pick-P4:2"
DATA=$OUT/data-sotk2
stage train-trsoxt2 train "$OUT/train-trsoxt2" $TRAIN --lr 3e-4 --init-from "$OUT/train-trsoxt" --steps "$STEPS"

# trials RUN PREFIX: RUN's 120 protocol trials (P1, P2, P4 on seeds 0 and 1) into
# OUT/eval-RUN-seedS/TASK, as stages PREFIXseedS-TASK; one trial at a time on each core, as the
# documented trials ran (--threads 1).
trials() {
  local run=$1 prefix=$2 seed
  local eval="--checkpoint $OUT/train-$run --trials $TRIALS --threads 1 --json"
  local e=$OUT/eval-$run-seed
  for seed in 0 1; do
    pair "${prefix}seed$seed-P1" "evaluate ${e}$seed/P1 --task P1 --seed $seed $eval" \
         "${prefix}seed$seed-P2" "evaluate ${e}$seed/P2 --task P2 --seed $seed $eval"
  done
  pair "${prefix}seed0-P4" "evaluate ${e}0/P4 --task P4 --seed 0 $eval" \
       "${prefix}seed1-P4" "evaluate ${e}1/P4 --task P4 --seed 1 $eval"
}
# runs NAME...: clap compare's arguments for these runs' trials (NAME=seed0,seed1).
runs() {
  local name
  for name in "$@"; do
    echo -n "$name=$OUT/eval-${name,,}-seed0,$OUT/eval-${name,,}-seed1 "
  done
}

# --- TRSOXT2 on the protocol's 120 trials ------------------------------------------------------
trials trsoxt2 eval-
stage compare bash -c "$CLAP compare $(runs TRSOXT2) > $OUT/compare.txt && cat $OUT/compare.txt"

# --- Round 3: placement takeovers led by TRSOXT2 -> TRSOXT3, TRSOXT3B ---------------------------
# P4's set-downs first: its first layer lands 33 mm off under TRSOXT2 (P1, P2: 7-9 mm), so P4
# and P2 get 300 takes each and P1 200, each mixed in twice onto round 2's mixture. TRSOXT3B is
# the same training with root seed 1: a recipe is scored over two trainings.
TK3=$OUT/corpus-takeover-soxt2
LEAD="--patches --picks 0 --placements 0 --colours mono --lead-policy $OUT/train-trsoxt2 --lead-seconds 20"
pair takeover-soxt2-place-P4 "collect $TK3/place-P4 --task P4 $LEAD --place-takeovers $(n 300 2) $LATER --seed 81" \
     takeover-soxt2-place-P2-P1 "collect $TK3/place-P2 --task P2 $LEAD --place-takeovers $(n 300 2) $LATER \
       --seed 82 && collect $TK3/place-P1 --task P1 $LEAD --place-takeovers $(n 200 2) --seed 83"
stage mix-sotk3 mix "$OUT/data-sotk3" "$OUT/data-sotk2" "$TK3/place-P4:2" "$TK3/place-P2:2" "$TK3/place-P1:2"
DATA=$OUT/data-sotk3
stage train-trsoxt3 train "$OUT/train-trsoxt3" $TRAIN --lr 3e-4 --init-from "$OUT/train-trsoxt2" --steps "$STEPS"
stage train-trsoxt3b train "$OUT/train-trsoxt3b" $TRAIN --lr 3e-4 --init-from "$OUT/train-trsoxt2" --steps "$STEPS" \
  --seed 1
trials trsoxt3 eval-trsoxt3-
trials trsoxt3b eval-trsoxt3b-
stage compare-trsoxt3 bash -c "$CLAP compare $(runs TRSOXT2 TRSOXT3 TRSOXT3B) > $OUT/compare-trsoxt3.txt && \
  cat $OUT/compare-trsoxt3.txt"
[ "$LIST" = 1 ] || echo "== chain done: $OUT/compare.txt (TRSOXT2), $OUT/compare-trsoxt3.txt (round 3)"
