#!/usr/bin/env bash
# The "learning to recover" ablation (issue 16), one change per row, NCP, free protocol,
# forest static-clear, the same evaluation seeds and n for every row (see README "Teaching the
# networks to recover"). Resumable: rerun the same command. Usage: scripts/ablation_recover.sh OUT
set -euo pipefail
OUT=${1:-ablation}
N=${N:-24}; EPOCHS=${EPOCHS:-8}; TRIALS=${TRIALS:-30}; SIZE=${SIZE:-64}; MODEL=${MODEL:-ncp}
W=${WORKERS:-2}; ROUNDS=${ROUNDS:-2}; DAGGER_EPISODES=${DAGGER_EPISODES:-16}
mkdir -p "$OUT"
t() { local s=$(date +%s); "$@"; echo "[$(date +%T)] $(( $(date +%s) - s )) s: $*" >> "$OUT/times.log"; }
t causalnav collect --out "$OUT/data-expert" --episodes "$N" --image-size "$SIZE" --seed 11 --yaw velocity --workers "$W" --no-progress
t causalnav collect --out "$OUT/data-noise" --episodes "$N" --image-size "$SIZE" --seed 11 --yaw velocity --workers "$W" --no-progress \
  --noise 0.5 --noise-hold 0.5 --start-yaw-offset 15
train() { causalnav train --data "$1" --model "$MODEL" --epochs "$EPOCHS" --stride 8 --out "$2" --label "$3" --no-progress 2>&1 | grep -E "best val loss|error" ; }
t train "$OUT/data-expert" "$OUT/runs-bc" displacement
t train "$OUT/data-expert" "$OUT/runs-expert" expert
t train "$OUT/data-noise" "$OUT/runs-noise" expert
run() { ls -d "$1"/*/"$MODEL"/seed0; }
# DAgger from the expert-label run; its round-0 and baseline evaluations are the rows of those
t causalnav dagger --run "$(run "$OUT/runs-expert")" --out "$OUT/dagger" --rounds "$ROUNDS" --episodes "$DAGGER_EPISODES" \
  --epochs 4 --eval-trials "$TRIALS" --workers "$W" --no-progress --data "$OUT/data-expert" 2>&1 | grep -vE "Warning|warn|Tip|GPU|TPU|Trainer|Restoring|Loaded"
t causalnav evaluate --pilot "$(run "$OUT/runs-bc")" --pilot "$(run "$OUT/runs-noise")" --task static --weather clear --protocol free \
  --trials "$TRIALS" --seed 777 --workers "$W" --out "$OUT/eval" --no-progress 2>&1 | tail -12
