#!/bin/bash
# The before/after check of issue 15: collect, train, evaluate with fixed seeds under SRC into OUTROOT.
# usage: scripts/before_after_pipeline.sh SRC OUTROOT   (then compare with scripts/compare_datasets.py)
set -e
SRC=$1; OUT=$2
export PYTHONPATH=$SRC OMP_NUM_THREADS=1 MUJOCO_GL=egl
mkdir -p $OUT
cd $OUT
causalnav collect --task static --world forest --episodes 3 --workers 1 --seed 0 --image-size 32 --out $OUT/data --no-progress
causalnav collect --task occlusion --world forest --episodes 2 --workers 1 --seed 1 --image-size 32 --out $OUT/data-occ --no-progress
causalnav train --data $OUT/data --epochs 1 --out $OUT/runs --device cpu --window 16 --val-stride 8
RUN=$(ls -d $OUT/runs/*/*/seed0)
echo RUN=$RUN
for proto in paper free; do
  causalnav evaluate -p $RUN -p expert -p straight -p forward --out $OUT/evals --task static --protocol $proto --trials 3 --seed 0 --time-limit 10 --video 1 --no-progress
done
causalnav evaluate -p straight --out $OUT/evals --task occlusion --trials 2 --seed 0 --time-limit 10 --no-progress
