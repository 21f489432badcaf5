#!/usr/bin/env bash
# The photometric-augmentation ablation (issue 26 item 8): does `train --augment photometric`
# (haze, exposure, blur and sensor noise drawn per window on the clear training frames) carry
# the table4 recipe's static runs through weather they never saw? Two rows, each model, seed 0:
#   plain      RESULTS/runs/yaw-velocity/static-forest/<model>/seed0, the table4 run itself
#   augmented  the same training (every setting read from that run's config.json) + photometric
# flown on the static cells (clear, fog, light rain, heavy rain, occlusion) under free at the
# table4 preset's seed (RESULTS/preset.toml) and cube, TRIALS per cell, the baselines (expert,
# straight, forward) in both row folders (eval-plain, eval-augmented: the two rows' runs share a
# pilot name). A plain or baseline cell table4 already flew is copied from RESULTS/evals, and so
# not flown again, only where its settings.json equals what this evaluation asks (the seed,
# trials, cube, time limit, checkpoint digest, ...) and it holds all its trials; `evaluate` then
# reuses it (and checks the settings once more), and flies every other cell.
# Resumable: rerun the same command.
# Usage: [TRIALS=30 MODELS="ncp lstm cnn" CELLS=... WORKERS=2 THREADS=] scripts/ablation_augment.sh OUT RESULTS
set -euo pipefail
USAGE='usage: [TRIALS=30 MODELS="ncp lstm cnn" ...] scripts/ablation_augment.sh OUT RESULTS'
OUT=${1:?$USAGE}; RESULTS=${2:?$USAGE}
TRIALS=${TRIALS:-30}; MODELS=${MODELS:-"ncp lstm cnn"}; W=${WORKERS:-2}
CELLS=${CELLS:-"static-clear static-fog static-light-rain static-heavy-rain occlusion-clear"}
DATA=$RESULTS/data/static-forest-yaw-velocity; RUNS=$RESULTS/runs/yaw-velocity/static-forest
BASELINES="expert straight forward"
[[ -f $RESULTS/preset.toml && -d $DATA ]] || { echo "$RESULTS is not a table4 results folder (no preset.toml or $DATA)" >&2; exit 2; }
mkdir -p "$OUT"
t() { local s=$(date +%s); "$@"; echo "[$(date +%T)] $(( $(date +%s) - s )) s: $*" >> "$OUT/times.log"; }
read -r SEED TARGET < <(python -c 'import sys, tomllib; p = tomllib.load(open(sys.argv[1], "rb"))
print(p["seed"], p["data"].get("target_size", 0.5))' "$RESULTS/preset.toml")
cells=(); for c in $CELLS; do cells+=(--cells "$c"); done
base=(); for b in $BASELINES; do base+=(--pilot "$b"); done
trained() { [[ -f $1/summary.json ]] && grep -q '"finished": true' "$1/summary.json"; }
# the training options of a run, from its config.json (model settings as --set, its augmentations kept)
# (THREADS, if set, replaces its torch threads: table4 trained two runs at once, one thread each)
train_args() { python -c 'import json, os, sys; t = json.load(open(sys.argv[1]))["train"]
args = ["--epochs", t["epochs"], "--window", t["window"], "--stride", t["stride"], "--val-stride", t["val_stride"],
        "--batch-size", t["batch_size"], "--lr", t["lr"], "--label", t["label"], "--seed", t["seed"]]
threads = os.environ.get("THREADS") or t.get("threads")
args += ["--threads", threads] if threads else []
for k, v in sorted(t["model_overrides"].items()): args += ["--set", f"{k}={v}"]
for a in t.get("augment", []): args += ["--augment", a]
print("\n".join(map(str, args)))' "$1/config.json"; }
# copy into DST the cells of RESULTS/evals whose stored settings equal those asked (see the top)
reuse() { python - "$RESULTS/evals" "$1" "$SEED" "$TRIALS" "$TARGET" "$CELLS" "${@:2}" <<'EOF'
import json, shutil, sys
from pathlib import Path

from causalnav.evaluation import EvalConfig
from causalnav.evaluation.cells import resolve_cells
from causalnav.evaluation.evaluate import cell_folder, cell_settings, flown_as, read_records, resolve_pilot

src, dst, seed, trials, target, cells, pilots = (Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3]),
                                                  int(sys.argv[4]), float(sys.argv[5]), sys.argv[6].split(), sys.argv[7:])
config = EvalConfig(pilots=tuple(pilots), cells=tuple(cells), protocol="free", trials=trials, seed=seed,
                    out=str(src), target_size=target, progress=False)
for pilot in (resolve_pilot(p, None, config.protocol) for p in pilots):
    for asked in resolve_cells(cells):
        protocol, cell = flown_as(pilot.spec, config.protocol, asked)
        a, b = (cell_folder(root, pilot, protocol, config.world_kind, cell) for root in (src, dst))
        if b.exists():
            continue
        wanted = json.loads(json.dumps({**cell_settings(config, pilot, cell), "protocol": protocol}))
        stored = json.loads((a / "settings.json").read_text()) if (a / "settings.json").is_file() else {}
        diffs = [f"{k} {stored.get(k)!r} (asked {wanted.get(k)!r})" for k in sorted(set(stored) | set(wanted))
                 if k not in ("code_version", "stands_for", "protocols_for") and stored.get(k) != wanted.get(k)]
        n = len(read_records(a))
        if stored and not diffs and n == trials:
            shutil.copytree(a, b)
            print(f"reused {a}: the same settings, {n} trials")
        else:
            why = "not flown" if not stored else "; ".join(diffs) or f"{n} of {trials} trials"
            print(f"flying {pilot.key} {asked.name}: {why}")
EOF
}
for m in $MODELS; do
  plain=$RUNS/$m/seed0
  trained "$plain" || { echo "$plain is no finished table4 run" >&2; exit 2; }
  aug=$OUT/runs-augmented/static-forest/$m/seed0
  if ! trained "$aug"; then
    mapfile -t args < <(train_args "$plain")
    t causalnav train --data "$DATA" --model "$m" "${args[@]}" --augment photometric --out "$OUT/runs-augmented" \
      --no-progress 2>&1 | { grep -E "best val loss|rror" || true; }
    trained "$aug"
  fi
  t reuse "$OUT/eval-plain" "$plain" $BASELINES
  for row in plain augmented; do
    r=$plain
    if [[ $row == augmented ]]; then  # the baselines as eval-plain holds them (flown once)
      r=$aug; mkdir -p "$OUT/eval-augmented"
      for b in $BASELINES; do [[ -e $OUT/eval-augmented/$b ]] || cp -r "$OUT/eval-plain/$b" "$OUT/eval-augmented/$b"; done
    fi
    t causalnav evaluate --pilot "$r" "${base[@]}" "${cells[@]}" --protocol free --trials "$TRIALS" --seed "$SEED" \
      --workers "$W" --target-size "$TARGET" --out "$OUT/eval-$row" --no-progress 2>&1 | { grep -iE -A8 "error" || true; }
  done
done
for row in plain augmented; do
  echo; echo "== row $row ($OUT/eval-$row)"
  causalnav table closed-loop "$OUT/eval-$row" --paired 2>&1 | sed '/^wrote /,$d'
done
# the two rows on the same starts (augmented minus plain), and why the flights failed
mods=(); for m in $MODELS; do mods+=(--model "$m"); done
causalnav table rows plain="$OUT/eval-plain" augmented="$OUT/eval-augmented" "${mods[@]}" --out "$OUT/rows.md" \
  | sed '/^wrote /d'
