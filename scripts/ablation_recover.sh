#!/usr/bin/env bash
# The "learning to recover" ablation (issue 16): one change per row, cumulative, every model,
# the free protocol, forest static-clear, the same evaluation seeds (777) and n for every row.
#   row 1 behaviour cloning      displacement labels, expert data            (runs-bc)
#   row 2 + expert labels        --label expert, the same data               (runs-expert)
#   row 3 + noise/start offsets  --label expert, data with DART noise + offsets (runs-noise)
#   rows 4.. + DAgger round k    from row 3's run, rounds retrained with the noise data (dagger/<model>)
# Baselines (expert, straight, forward) are flown once per DAgger folder on the same seeds.
# Resumable: rerun the same command. Usage: scripts/ablation_recover.sh OUT
set -euo pipefail
OUT=${1:-ablation}
N=${N:-40}; EPOCHS=${EPOCHS:-8}; TRIALS=${TRIALS:-50}; SIZE=${SIZE:-64}; MODELS=${MODELS:-"ncp lstm cnn"}
W=${WORKERS:-2}; ROUNDS=${ROUNDS:-2}; DAGGER_EPISODES=${DAGGER_EPISODES:-16}; DAGGER_EPOCHS=${DAGGER_EPOCHS:-4}
NOISE=${NOISE:-0.5}; OFFSET=${OFFSET:-15}
mkdir -p "$OUT"
t() { local s=$(date +%s); "$@"; echo "[$(date +%T)] $(( $(date +%s) - s )) s: $*" >> "$OUT/times.log"; }
quiet() { grep -vE "Warning|warn\(|warnings.warn|Tip|GPU|TPU|Trainer|Restoring|Loaded|^ *$|pilot.reset|return cls" || true; }
t causalnav collect --out "$OUT/data-expert" --episodes "$N" --image-size "$SIZE" --seed 11 --yaw velocity --workers "$W" --no-progress
t causalnav collect --out "$OUT/data-noise" --episodes "$N" --image-size "$SIZE" --seed 11 --yaw velocity --workers "$W" --no-progress \
  --noise "$NOISE" --noise-hold 0.5 --start-yaw-offset "$OFFSET"
train() { causalnav train --data "$1" --model "$2" --epochs "$EPOCHS" --stride 8 --out "$3" --label "$4" --no-progress 2>&1 | grep -E "best val loss|error" ; }
run() { ls -d "$1"/*/"$2"/seed0; }
for m in $MODELS; do
  t train "$OUT/data-expert" "$m" "$OUT/runs-bc" displacement
  t train "$OUT/data-expert" "$m" "$OUT/runs-expert" expert
  t train "$OUT/data-noise" "$m" "$OUT/runs-noise" expert
  t causalnav evaluate --pilot "$(run "$OUT/runs-bc" "$m")" --pilot "$(run "$OUT/runs-expert" "$m")" \
    --task static --weather clear --protocol free --trials "$TRIALS" --seed 777 --workers "$W" --out "$OUT/eval" --no-progress 2>&1 | quiet | tail -4
  t causalnav dagger --run "$(run "$OUT/runs-noise" "$m")" --data "$OUT/data-noise" --out "$OUT/dagger/$m" --rounds "$ROUNDS" \
    --episodes "$DAGGER_EPISODES" --epochs "$DAGGER_EPOCHS" --eval-trials "$TRIALS" --eval-seed 777 --workers "$W" --no-progress 2>&1 | quiet
done
