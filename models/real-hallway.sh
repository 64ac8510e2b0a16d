#!/usr/bin/env bash
# Recipe of the real-hallway reference models: the 42 frames of ../shared/data/rtabmap-hallway
# (beside the checkout; never copied into it), keypoint percepts (build-model's defaults since
# 2026-12-23, docs/results/percepts.md sixteenth round), and one model per target place with the
# WM (one chunk, the joint vote), perceptron and SVM trained on its label column: models/real-hallway-exit_door.h5 and
# models/real-hallway-poster_wall.h5. Environment: BUILD_DIR (default build), DATA (default
# ../shared/data/rtabmap-hallway), SEED (default 1), DEVICE (default auto).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BUILD_DIR:-build}/bin
DATA=${DATA:-../shared/data/rtabmap-hallway}
[ -x "$BIN/build-model" ] || { echo "real-hallway.sh: $BIN/build-model missing; run scripts/build first" >&2; exit 2; }
[ -f "$DATA/labels.csv" ] || { echo "real-hallway.sh: $DATA/labels.csv not found (the shared real hallway)" >&2; exit 2; }
for target in exit_door poster_wall; do
  "$BIN/build-model" --images "$DATA/labels.csv" --out "models/real-hallway-$target.h5" --seed "${SEED:-1}" \
    --device "${DEVICE:-auto}" --units orb --labels "$DATA/labels.csv" --target "$target"
done
