#!/usr/bin/env bash
# Recipe of the simulated-hallway reference model (models/hallway-sim.h5): the percepts of the
# `percepts` preset's 20 training frames with the recommended settings (docs/results/percepts.md),
# the WM (size 3), perceptron and SVM trained on the `exp2` preset's labels. The frames are
# rendered into models/data/hallway-sim/ (deterministic from SEED). Environment: BUILD_DIR
# (default build), SEED (default 1), DEVICE (default auto).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BUILD_DIR:-build}/bin
SEED=${SEED:-1}
DATA=models/data/hallway-sim
[ -x "$BIN/build-model" ] && [ -x "$BIN/make-hallway" ] || {
  echo "hallway-sim.sh: $BIN/build-model or $BIN/make-hallway missing; run scripts/build first" >&2; exit 2; }
"$BIN/make-hallway" --preset percepts --out "$DATA/percepts" --seed "$SEED"
"$BIN/make-hallway" --preset exp2 --out "$DATA/exp2" --seed "$SEED"
"$BIN/build-model" --images "$DATA/percepts/train" --out models/hallway-sim.h5 --seed "$SEED" \
  --device "${DEVICE:-auto}" --units windows --bins 10x5x5 --achromatic --min-cluster-size 0.005 \
  --labels "$DATA/exp2/labels.csv" --target target --wm-size 3 --epsilon 0.05
