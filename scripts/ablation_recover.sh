#!/usr/bin/env bash
# The "learning to recover" ablation (issue 16): one change per row, cumulative, each model, the
# free protocol, forest static-clear, the same evaluation seeds (777) and n for every row.
#   bc      behaviour cloning: displacement labels, expert data               (runs-bc)
#   expert  + expert labels (--label expert), the same data                   (runs-expert)
#   noise   + DART noise and start offsets in the data, expert labels         (runs-noise)
#   dagger  + DAgger rounds 1..ROUNDS from the noise run, retrained on the noise data + rounds
# The baselines (expert, straight, forward) are flown in every DAgger folder on the same seeds.
# TARGET=1.0 collects and flies a 1 m target cube (the paper's voxel) instead of 0.5 m.
# Resumable: rerun the same command. Usage: [N=40 TRIALS=50 ...] scripts/ablation_recover.sh OUT
set -euo pipefail
OUT=${1:-ablation}
N=${N:-40}; EPOCHS=${EPOCHS:-8}; TRIALS=${TRIALS:-50}; SIZE=${SIZE:-64}; MODELS=${MODELS:-"ncp lstm cnn"}
W=${WORKERS:-2}; ROUNDS=${ROUNDS:-2}; DAGGER_EPISODES=${DAGGER_EPISODES:-16}; DAGGER_EPOCHS=${DAGGER_EPOCHS:-4}
NOISE=${NOISE:-0.5}; OFFSET=${OFFSET:-15}; TARGET=${TARGET:-0.5}; ROWS=${ROWS:-"bc expert noise dagger"}
has() { [[ " $ROWS " == *" $1 "* ]]; }
mkdir -p "$OUT"
t() { local s=$(date +%s); "$@"; echo "[$(date +%T)] $(( $(date +%s) - s )) s: $*" >> "$OUT/times.log"; }
quiet() { grep -vE "Warning|warn\(|warnings.warn|Tip|GPU|TPU|Trainer|Restoring|Loaded|^ *$|pilot.reset|return cls" || true; }
collect() { causalnav collect --out "$1" --episodes "$N" --image-size "$SIZE" --seed 11 --yaw velocity --workers "$W" \
  --target-size "$TARGET" --no-progress "${@:2}"; }
train() { causalnav train --data "$1" --model "$2" --epochs "$EPOCHS" --stride 8 --out "$3" --label "$4" --no-progress 2>&1 \
  | grep -E "best val loss|error" ; }
run() { ls -d "$1"/*/"$2"/seed0; }
if has bc || has expert; then t collect "$OUT/data-expert"; fi
if has noise || has dagger; then t collect "$OUT/data-noise" --noise "$NOISE" --noise-hold 0.5 --start-yaw-offset "$OFFSET"; fi
for m in $MODELS; do
  # one evaluation folder per row: two runs of one model and seed share a pilot name
  evaluate() { t causalnav evaluate --pilot "$(run "$OUT/runs-$1" "$m")" --task static --weather clear --protocol free \
    --trials "$TRIALS" --seed 777 --workers "$W" --target-size "$TARGET" --out "$OUT/eval-$1" --no-progress 2>&1 | quiet | tail -4; }
  if has bc; then t train "$OUT/data-expert" "$m" "$OUT/runs-bc" displacement; evaluate bc; fi
  if has expert; then t train "$OUT/data-expert" "$m" "$OUT/runs-expert" expert; evaluate expert; fi
  if has noise || has dagger; then t train "$OUT/data-noise" "$m" "$OUT/runs-noise" expert; fi
  # the noise run is the DAgger folder's round 0 (evaluated there, beside the baselines)
  if has noise || has dagger; then
    t causalnav dagger --run "$(run "$OUT/runs-noise" "$m")" --data "$OUT/data-noise" --out "$OUT/dagger/$m" \
      --rounds "$(has dagger && echo "$ROUNDS" || echo 1)" --episodes "$DAGGER_EPISODES" --epochs "$DAGGER_EPOCHS" \
      --eval-trials "$TRIALS" --eval-seed 777 --workers "$W" --no-progress 2>&1 | quiet
  fi
done
