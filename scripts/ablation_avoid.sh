#!/usr/bin/env bash
# The avoid-label ablation (issue 27): one change per row, each model, the recipe (noisy data,
# 1 m cube, keypoint readout, velocity yaw, the free protocol), the same evaluation seed (777)
# and n for every row, on static-clear and static-detour-clear:
#   target        the recipe: trained on target labels (--label target)               (runs-target)
#   avoid         the same data relabelled (data relabel --label avoid), --label avoid (runs-avoid)
#   avoid+dagger  the avoid run + one DAgger round (continues with the avoid label)  (dagger/<model>)
# One evaluation folder per row (eval-target, eval-avoid, eval-avoid-dagger): a model's runs share
# a pilot name, and the closed-loop table groups a folder's runs by model. The baselines (expert,
# straight, forward) stand in every row folder. The DAgger folder flies the avoid run (round 0),
# the round-1 run and the baselines on the same seeds (each model's DAgger folder flies the
# baselines anew: `dagger` starts only in an empty folder); the rows' folders get copies of those
# cells (the first model's baselines), and `evaluate` reuses a copied cell only when its
# settings are the ones asked (else it stops and names the difference).
# DATA: a dataset to use (e.g. a table4 results folder's RESULTS/data/static-forest-yaw-velocity;
# its relabel/avoid/ labels are written beside its episodes), else the recipe's N episodes are
# collected into OUT/data (seed 0, as table4's).
# Resumable: rerun the same command.
# Usage: [N=300 TRIALS=50 EPOCHS=4 MODELS="ncp lstm cnn" DAGGER_EPISODES=16 WORKERS=2 ...] scripts/ablation_avoid.sh OUT [DATA]
set -euo pipefail
OUT=${1:?usage: [N=300 TRIALS=50 EPOCHS=4 MODELS="ncp lstm cnn" ...] scripts/ablation_avoid.sh OUT [DATA]}
DATA=${2:-}
N=${N:-300}; EPOCHS=${EPOCHS:-4}; TRIALS=${TRIALS:-50}; SIZE=${SIZE:-64}; MODELS=${MODELS:-"ncp lstm cnn"}
WINDOW=${WINDOW:-64}; STRIDE=${STRIDE:-16}; BATCH=${BATCH:-8}; W=${WORKERS:-2}; SEED=${SEED:-777}
DAGGER_EPISODES=${DAGGER_EPISODES:-16}; DAGGER_EPOCHS=${DAGGER_EPOCHS:-4}
NOISE=${NOISE:-0.5}; OFFSET=${OFFSET:-15}; TARGET=${TARGET:-1.0}; CELLS=${CELLS:-"static-clear static-detour-clear"}
BASELINES="expert straight forward"
mkdir -p "$OUT"
t() { local s=$(date +%s); "$@"; echo "[$(date +%T)] $(( $(date +%s) - s )) s: $*" >> "$OUT/times.log"; }
quiet() { grep -vE "Warning|warn\(|warnings.warn|Tip|GPU|TPU|Trainer|Restoring|Loaded|^ *$|pilot.reset|return cls" || true; }
if [[ -z $DATA ]]; then
  DATA=$OUT/data
  t causalnav collect --out "$DATA" --task static --episodes "$N" --image-size "$SIZE" --seed 0 --yaw velocity \
    --workers "$W" --noise "$NOISE" --noise-hold 0.5 --start-yaw-offset "$OFFSET" --target-size "$TARGET" --no-progress
else
  # fly the cube the data was collected with (the DAgger folder's evaluations use the dataset's)
  TARGET=$(python -c 'import sys; from causalnav.data.reader import open_dataset
print(open_dataset(sys.argv[1]).config.get("task_options", {}).get("target_size", 0.5))' "$DATA")
fi
t causalnav data relabel "$DATA" --label avoid --no-progress
cells=(); dcells=(); for c in $CELLS; do cells+=(--cells "$c"); dcells+=(--cell "$c"); done
base=(); for b in $BASELINES; do base+=(--pilot "$b"); done
trained() { [[ -f $1/summary.json ]] && grep -q '"finished": true' "$1/summary.json"; }
train() {  # DIR LABEL: the recipe's training of model $m on DATA, labels LABEL, into DIR (skipped once finished)
  local run; run=$(ls -d "$1"/*/"$m"/seed0 2>/dev/null || true)
  if [[ -n $run ]] && trained "$run"; then return; fi
  t causalnav train --data "$DATA" --model "$m" --epochs "$EPOCHS" --window "$WINDOW" --stride "$STRIDE" \
    --batch-size "$BATCH" --label "$2" --set readout=keypoints --out "$1" --no-progress 2>&1 | { grep -E "best val loss|rror" || true; }
  trained "$(ls -d "$1"/*/"$m"/seed0)"
}
run() { ls -d "$1"/*/"$2"/seed0; }
# copy the finished cell folders of pilot folders SRC/<name> into DST/ (kept where DST has them)
seed_cells() { local src=$1 dst=$2; shift 2; mkdir -p "$dst"
  for name in "$@"; do [[ -d $src/$name && ! -e $dst/$name ]] && cp -r "$src/$name" "$dst/$name"; done; true; }
first=""
for m in $MODELS; do
  train "$OUT/runs-target" target
  train "$OUT/runs-avoid" avoid
  # the avoid run is the DAgger folder's round 0, flown there beside the baselines
  d=$OUT/dagger/$m
  if [[ ! -f $d/round-1/summary.json || ! -f $d/dagger.md ]]; then
    t causalnav dagger --run "$(run "$OUT/runs-avoid" "$m")" --data "$DATA" --out "$d" --rounds 1 \
      --episodes "$DAGGER_EPISODES" --epochs "$DAGGER_EPOCHS" --eval-trials "$TRIALS" --eval-seed "$SEED" \
      "${dcells[@]}" --workers "$W" --no-progress 2>&1 | quiet
  fi
  first=${first:-$d}
  key=$(basename "$(ls -d "$d"/round-0/eval/"$m"-seed*)")
  seed_cells "$first/baselines" "$OUT/eval-target" $BASELINES
  seed_cells "$first/baselines" "$OUT/eval-avoid" $BASELINES
  seed_cells "$first/baselines" "$OUT/eval-avoid-dagger" $BASELINES
  seed_cells "$d/round-0/eval" "$OUT/eval-avoid" "$key"
  seed_cells "$d/round-1/eval" "$OUT/eval-avoid-dagger" "$key"
  # every row through evaluate: it flies what is missing (the target run) and reuses the copies
  # only where their settings are the ones asked (else it stops and names the difference)
  for row in target avoid avoid-dagger; do
    case $row in target) r=$(run "$OUT/runs-target" "$m");; avoid) r=$(run "$OUT/runs-avoid" "$m");;
      avoid-dagger) r=$(run "$d/round-1/runs" "$m");; esac
    t causalnav evaluate --pilot "$r" "${base[@]}" "${cells[@]}" --protocol free --trials "$TRIALS" --seed "$SEED" \
      --workers "$W" --target-size "$TARGET" --out "$OUT/eval-$row" --no-progress 2>&1 | { grep -iE -A8 "error" || true; }
  done
done
for row in target avoid avoid-dagger; do
  echo; echo "== row ${row/avoid-dagger/avoid+dagger} ($OUT/eval-$row)"
  causalnav table closed-loop "$OUT/eval-$row" --paired 2>&1 | sed '/^wrote /,$d' 
done
# the rows against each other on the same starts, and why the flights failed (not in the table)
mods=(); for m in $MODELS; do mods+=(--model "$m"); done
causalnav table rows target="$OUT/eval-target" avoid="$OUT/eval-avoid" avoid+dagger="$OUT/eval-avoid-dagger" \
  "${mods[@]}" --out "$OUT/rows.md" | sed '/^wrote /d'
