#!/usr/bin/env bash
# The exact recipe of the shipped checkpoint lime_sim/checkpoints/lime-small/ (2-core CPU, ~2 h).
#   bash scripts/train_default.sh            # mine train + val, train, write the report
# Environment: DATA (default /work/data/lime-default), TRAIN_SCENES (400), VAL_SCENES (40),
# WORKERS (2), MAX_MINUTES (60), THREADS (1), CKPT (runs/lime-small-train), SHIP (lime_sim/checkpoints/lime-small),
# SKIP_MINE (1 = use the mined folders as they are), STAGE2_MINUTES (55; 0 = no second stage), CKPT2 (runs/lime-small-stage2).
# Stage 1 trains as the paper does (pose loss on detached hidden states); stage 2 warm-starts from it with
# --pose-grad (the pose loss also trains the small backbone, which has no pretrained features) at lr 5e-4.
# THREADS=1: on the shared 2-core machine a 2-thread torch step was 5-10x slower than a 1-thread one while
# other jobs ran (OpenMP threads wait on each other); on an idle machine THREADS=2 is faster.
# Every stage resumes: mining skips finished shards, training continues from CKPT/train_state.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
DATA=${DATA:-/work/data/lime-default}
TRAIN_SCENES=${TRAIN_SCENES:-400}
VAL_SCENES=${VAL_SCENES:-40}
WORKERS=${WORKERS:-2}
MAX_MINUTES=${MAX_MINUTES:-60}
THREADS=${THREADS:-1}
CKPT=${CKPT:-runs/lime-small-train}
SHIP=${SHIP:-lime_sim/checkpoints/lime-small}
TIMINGS="$DATA/timings.json"
mkdir -p "$DATA"
stamp() { date +%s; }
record() {  # stage seconds
  $PY - "$TIMINGS" "$1" "$2" <<'PY'
import json, sys, os
p, k, v = sys.argv[1], sys.argv[2], float(sys.argv[3])
d = json.load(open(p)) if os.path.exists(p) else {}
d[k] = d.get(k, 0.0) + v
json.dump(d, open(p, "w"), indent=1)
PY
}

if [ -z "${SKIP_MINE:-}" ]; then
t=$(stamp)
$PY -m lime_sim.cli.main mine --split train --scenes "$TRAIN_SCENES" --workers "$WORKERS" --out "$DATA/train"
record mine_train $(( $(stamp) - t ))

t=$(stamp)
$PY -m lime_sim.cli.main mine --split val --scenes "$VAL_SCENES" --workers "$WORKERS" --out "$DATA/val"
record mine_val $(( $(stamp) - t ))
fi

if [ -n "${WAIT_FOR:-}" ]; then  # optional gate (a file whose presence starts training)
  while [ ! -e "$WAIT_FOR" ]; do sleep 10; done
fi

t=$(stamp)
RESUME=""
[ -f "$CKPT/train_state/state.json" ] && RESUME="--resume"
$PY -m lime_sim.cli.main train --data "$DATA/train" --val-data "$DATA/val" --out "$CKPT" \
    --max-minutes "$MAX_MINUTES" --threads "$THREADS" --noise-draws "${NOISE_DRAWS:-4}" $RESUME
record train $(( $(stamp) - t ))

FINAL="$CKPT"
PREVIOUS=""
STAGE2_MINUTES=${STAGE2_MINUTES:-55}
CKPT2=${CKPT2:-runs/lime-small-stage2}
if [ "$STAGE2_MINUTES" != "0" ]; then
  t=$(stamp)
  if [ -f "$CKPT2/train_state/state.json" ]; then S2="--resume"; else S2="--init-from $CKPT"; fi
  $PY -m lime_sim.cli.main train --data "$DATA/train" --val-data "$DATA/val" --out "$CKPT2" \
      --max-minutes "$STAGE2_MINUTES" --threads "$THREADS" --noise-draws "${NOISE_DRAWS:-4}" --lr 5e-4 --pose-grad $S2
  record train_stage2 $(( $(stamp) - t ))
  FINAL="$CKPT2"
  PREVIOUS="--previous $CKPT"
fi

mkdir -p "$SHIP"
cp "$FINAL/config.json" "$FINAL/model.safetensors" "$SHIP/"
cp "$FINAL/curves.png" "$SHIP/curves.png"
cp "$DATA/train/plots/balance.png" "$SHIP/dataset_balance.png"
$PY -m lime_sim.cli.main train-report "$FINAL" --data "$DATA/train" --val-data "$DATA/val" \
    --timings "$TIMINGS" --out "$SHIP/TRAINING_REPORT.md" $PREVIOUS
echo "shipped: $SHIP"
