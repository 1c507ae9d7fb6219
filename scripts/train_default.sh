#!/usr/bin/env bash
# The exact recipe of the shipped checkpoint lime_sim/checkpoints/lime-small/ (2-core CPU, at most 150 min:
# ~20 min of mining 500 train + 40 val scenes, a training run of STEPS (3600) steps, ~60-70 min on 1-2 threads, capped at
# MAX_MINUTES (110), then (v5) a second stage of STEPS2 (1500) steps, ~13-20 min, and the sampling noise scale
# chosen on val (NOISE_SCALE, 0.3)), then (v6) ~7 min of mining the supplementary views and a third stage
# of STEPS3 (1500) steps, ~17 min: 19 + 7 + 69 + 20 + 17 = ~132 min measured; v7 (the default) adds ~9 min of mining the
# search clips and its stage 3 reads the three datasets (18.6 min measured, beside other jobs): ~142 min.
# RECIPE=v8 adds a fourth stage (walks to objects, below): ~20 + ~19 min more, ~181 min in all.
# v3 (grounded LIME): 256×144 frames with per-intent captions and start-frame target metadata, the
# space-to-depth stem with intent FiLM and a target pointer (training-time grounding losses, weight 0.5),
# gain input noise 0.1, subword tokenizer fallback.
# RECIPE=v4 (lime-small-v4, shipped beside the default): mirror augmentation 0.5 (image, motion, left/right words,
# grounding targets flipped together) and the pose head reading the target-pointer token as a global condition.
# RECIPE=v5: the v3 run (stage 1, CKPT1 = runs/lime-v3), then a second stage of STEPS2 (1500) steps at lr 5e-4 from it
# with --pointer-frame: the pose head predicts the motion in the start camera turned toward where the model's own
# target pointer sees the named object (rotated back at inference).
# RECIPE=v7 (the default, lime-small since session 8; v6 ships as lime-small-v6): v6 plus a dataset of search clips
# (`mine --activities look_around --tours 0 --kinds find`: stand in a room with an object out of view and turn on the spot,
# always to the left, until it is centred; 600 further train scenes and 40 val scenes, SEARCH_DATA), read by stage 3 beside
# the other two. One turning direction is a convention a memoryless searcher can learn: left and right turns average to
# standing still under the mean of the samples.
# RECIPE=v8 (lime-small-v8, session 10; the navigation checkpoint, not the default): v7 plus a dataset of walks to objects (`mine --activities walk_to --tours 0 --interactions 4
# --kinds navigate`: from another room along the shortest walk to an object, every pair asking "go to <it>" whether it
# is in view or not, half the walks starting with the gaze down or to a side; 500 further train scenes, 40 val scenes,
# WALK_DATA), and a fourth stage of STEPS4 (1500) steps at lr 3e-4 from stage 3 on the walks plus a replay of the
# v7 mix (the first 150 scenes of each of the three datasets, mined again with their own commands into REPLAY_DATA:
# a 150-scene mine balances its examples on its own, so it is not a slice of the 500/600-scene datasets).
# RECIPE=v9 (lime-small-v9, session 11; DAgger): v8, then DAGGER_ROUNDS (2) rounds of: the last checkpoint navigates
# (`navigate --split train`: 240, then 200 episodes on fresh train scenes), `mine --rollouts` turns every camera pose it
# visited into pairs along the shortest way to the episode's target (turning on the spot first when the way is beside or
# behind, a way behind by the left), and a stage of STEPS5 (1500) steps at lr 3e-4 from the last checkpoint trains on
# every round's rollouts (the newest twice) plus stage 4's data (DAGGER_DATA: /work/data/lime-v9d).
# RECIPE=v10 (lime-small-v10, session 12; the navigation checkpoint): v9, then walks that ARRIVE where the navigation
# judge calls the object reached (`data/trajectories.arrival`: within 0.85 of the size-adaptive threshold, the eye lowered
# toward low objects, the box framed; v8's and v9's walks ended 0.5-1.2 m from the footprint at eye height, beyond the
# threshold for 51 of 94 walks). Every navigation source is mined again with the new arrivals into ARRIVE_DATA
# (/work/data/lime-v10a): the v9 rounds' rollouts, a third round of v9's own rollouts (220 episodes, train offset 600)
# and the walks; a stage of STEPS5 from v9 on them (runs/lime-v10a); then a fourth DAgger round from that checkpoint
# (200 episodes, offset 1300) whose stage also says the intents about objects in more ways (--paraphrase 0.5), and a
# fifth (150 episodes, offset 2000; a stage of STEPS6, 1200 steps, also with --paraphrase).
# RECIPE=v11 (lime-small-v11, session 13; the navigation checkpoint): v10, then two more DAgger rounds rolled out with
# the deployed strategy (`navigate --strategy explore_then_mean`: 200 train episodes at offset 3200, then 150 at 2650)
# and mined with longer pairs (`mine --rollouts --rollout-gap 3:7`: 1.05-2.45 m along the way, or the arrival; v10's
# rollouts used 2:5), each with a stage at lr 3e-4 with --paraphrase 0.5 (STEPS5 1500 from v10 -> runs/lime-v15 on
# round 6 twice + v10's walks and replay; STEPS6 1200 from it -> runs/lime-v16 = v11 on round 6 + round 7 twice + the
# same). In session 13 the walks and the replay were mined again (same commands) into ROUND_DATA beside the rounds.
# Note: with today's code, RECIPE=v8 and v9 mine their walks and rollouts with the new arrivals too (they were mined
# before the change, commit f52d6ed).
# RECIPE=v6 (lime-small-v6, the default of session 7): the v5 run (stages 1 and 2), then a supplementary dataset of views from above and from behind
# (`mine --activities look_down,walk_behind,look_down,walk_behind,approach --tours 0 --kinds inspect,explore,navigate`:
# the kinds those clips are about, not the incidental "find" pairs of walking round an object; on 600 further train scenes and
# 60 val scenes, EXTRA_DATA), and a third stage of STEPS3 (1500) steps at lr 3e-4 from stage 2 on both datasets.
#   bash scripts/train_default.sh            # mine train + val, train, write the report
# Environment: DATA (default /work/data/lime-v3), TRAIN_SCENES (500), VAL_SCENES (40),
# WORKERS (2), STEPS (3600), MAX_MINUTES (110, a cap), THREADS (2), CKPT (runs/lime-small), SHIP (lime_sim/checkpoints/lime-small;
# empty = do not ship),
# RECIPE (v11 | v10 | v9 | v8 | v7 | v6 | v5 | v3 | v4), ROUND_DATA (v11: /work/data/lime-v11), STEPS2 (v5-v10: 1500), STEPS3 (v6-v10: 1500), STEPS4 (v8-v10: 1500), STEPS5 (v9, v10: 1500), DAGGER_ROUNDS (v9, v10: 2), DAGGER_DATA (v9, v10), ARRIVE_DATA (v10), PARAPHRASE (v10: 0.5), EXTRA_DATA (v6-v8:
# /work/data/lime-v6), SEARCH_DATA (v7, v8: /work/data/lime-v7), WALK_DATA (v8: /work/data/lime-v8w), REPLAY_DATA (v8: /work/data/lime-v8r), NOISE_SCALE (v5: 0.3), MIRROR (v4: 0.5), SKIP_MINE (1 = use the mined folders as they are), TIMINGS (DATA/timings.json), EXTRA (more `train` flags).
# The run deviates from the paper in one flag, --pose-grad: the pose loss also trains the small backbone,
# which has no pretrained features (the paper detaches the hidden states from the pose loss; with this
# from-scratch backbone that left the pose head weak, see TRAINING_REPORT.md).
# v2 note: an 85-minute run (7.5 epochs) overfitted (validation gain CE rose from 0.37 to 0.44); v3 trains 3600 steps (2.4 epochs).
# THREADS=2 on an idle machine (2.4-3.1 steps/s here); while other jobs run use THREADS=1: a 2-thread torch
# step was then 5-10x slower than a 1-thread one (OpenMP threads wait on each other).
# Every stage resumes: mining skips finished shards, training continues from CKPT/train_state.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
DATA=${DATA:-/work/data/lime-v3}
TRAIN_SCENES=${TRAIN_SCENES:-500}
VAL_SCENES=${VAL_SCENES:-40}
WORKERS=${WORKERS:-2}
# RECIPE=v7 (default): the shipped lime-small (v6's stages with the search clips added to stage 3); RECIPE=v6: lime-small-v6
# (v5, then the supplementary-views stage); RECIPE=v5: lime-small-v5
# (v3 stage, then the pointer-frame stage); RECIPE=v3: stage 1 alone
# (lime-small-v3, the previous default); RECIPE=v4: + mirror augmentation and the global pointer condition
# (lime-small-v4, which trained 3000 steps; see its report for the schedule change mid-run)
RECIPE=${RECIPE:-v7}
case "$RECIPE" in
  v3) RECIPE_FLAGS="--mirror 0 --no-global-pointer"; STEPS=${STEPS:-3600}
      SHIP=${SHIP-lime_sim/checkpoints/lime-small-v3} ;;
  v4) RECIPE_FLAGS="--mirror ${MIRROR:-0.5} --global-pointer"; STEPS=${STEPS:-3000}
      CKPT=${CKPT:-runs/lime-small-v4}; SHIP=${SHIP-lime_sim/checkpoints/lime-small-v4} ;;
  v5) RECIPE_FLAGS="--mirror 0 --no-global-pointer"; STEPS=${STEPS:-3600}
      CKPT2=${CKPT2:-runs/lime-v5}; CKPT=${CKPT1:-runs/lime-v3}; STEPS2=${STEPS2:-1500}
      SHIP=${SHIP-lime_sim/checkpoints/lime-small-v5} ;;
  v6) RECIPE_FLAGS="--mirror 0 --no-global-pointer"; STEPS=${STEPS:-3600}
      CKPT2=${CKPT2:-runs/lime-v5}; CKPT=${CKPT1:-runs/lime-v3}; STEPS2=${STEPS2:-1500}
      CKPT3=${CKPT3:-runs/lime-v6b}; STEPS3=${STEPS3:-1500}; EXTRA_DATA=${EXTRA_DATA:-/work/data/lime-v6}
      SHIP=${SHIP-lime_sim/checkpoints/lime-small-v6} ;;
  v7) RECIPE_FLAGS="--mirror 0 --no-global-pointer"; STEPS=${STEPS:-3600}
      CKPT2=${CKPT2:-runs/lime-v5}; CKPT=${CKPT1:-runs/lime-v3}; STEPS2=${STEPS2:-1500}
      CKPT3=${CKPT3:-runs/lime-v7}; STEPS3=${STEPS3:-1500}; EXTRA_DATA=${EXTRA_DATA:-/work/data/lime-v6}
      SEARCH_DATA=${SEARCH_DATA:-/work/data/lime-v7} ;;
  v8) RECIPE_FLAGS="--mirror 0 --no-global-pointer"; STEPS=${STEPS:-3600}
      CKPT2=${CKPT2:-runs/lime-v5}; CKPT=${CKPT1:-runs/lime-v3}; STEPS2=${STEPS2:-1500}
      CKPT3=${CKPT3:-runs/lime-v7}; STEPS3=${STEPS3:-1500}; EXTRA_DATA=${EXTRA_DATA:-/work/data/lime-v6}
      SEARCH_DATA=${SEARCH_DATA:-/work/data/lime-v7}; CKPT4=${CKPT4:-runs/lime-v8}; STEPS4=${STEPS4:-1500}
      WALK_DATA=${WALK_DATA:-/work/data/lime-v8w}; REPLAY_DATA=${REPLAY_DATA:-/work/data/lime-v8r}
      SHIP=${SHIP-lime_sim/checkpoints/lime-small-v8} ;;
  v11) ROUND_DATA=${ROUND_DATA:-/work/data/lime-v11}; SHIP=${SHIP-lime_sim/checkpoints/lime-small-v11} ;&  # and v10's
  v10) ARRIVE_DATA=${ARRIVE_DATA:-/work/data/lime-v10a}; PARAPHRASE=${PARAPHRASE:-0.5}
      SHIP=${SHIP-lime_sim/checkpoints/lime-small-v10} ;&  # and then v9's settings
  v9) RECIPE_FLAGS="--mirror 0 --no-global-pointer"; STEPS=${STEPS:-3600}
      CKPT2=${CKPT2:-runs/lime-v5}; CKPT=${CKPT1:-runs/lime-v3}; STEPS2=${STEPS2:-1500}
      CKPT3=${CKPT3:-runs/lime-v7}; STEPS3=${STEPS3:-1500}; EXTRA_DATA=${EXTRA_DATA:-/work/data/lime-v6}
      SEARCH_DATA=${SEARCH_DATA:-/work/data/lime-v7}; CKPT4=${CKPT4:-runs/lime-v8}; STEPS4=${STEPS4:-1500}
      WALK_DATA=${WALK_DATA:-/work/data/lime-v8w}; REPLAY_DATA=${REPLAY_DATA:-/work/data/lime-v8r}
      DAGGER_DATA=${DAGGER_DATA:-/work/data/lime-v9d}; DAGGER_ROUNDS=${DAGGER_ROUNDS:-2}; STEPS5=${STEPS5:-1500}
      SHIP=${SHIP-lime_sim/checkpoints/lime-small-v9} ;;
  *) echo "RECIPE must be v3, v4, v5, v6, v7, v8, v9, v10 or v11, got $RECIPE" >&2; exit 2 ;;
esac
STEPS=${STEPS:-3600}  # v3: 2.4 passes over the ~47k balanced examples (batch 32)
MAX_MINUTES=${MAX_MINUTES:-110}
THREADS=${THREADS:-2}
CKPT=${CKPT:-runs/lime-small}
SHIP=${SHIP-lime_sim/checkpoints/lime-small}
TIMINGS=${TIMINGS:-$DATA/timings.json}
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
if { [ "$RECIPE" = v6 ] || [ "$RECIPE" = v7 ] || [ "$RECIPE" = v8 ]; } && [ -z "${SKIP_MINE:-}" ]; then  # the supplementary views from above and from behind
  ACTS=look_down,walk_behind,look_down,walk_behind,approach
  t=$(stamp)
  $PY -m lime_sim.cli.main mine --split train --offset 500 --scenes 600 --tours 0 --interactions 6 --activities $ACTS \
      --seed 1 --kinds inspect,explore,navigate --workers "$WORKERS" --out "$EXTRA_DATA/train-extra"
  $PY -m lime_sim.cli.main mine --split val --offset 100 --scenes 60 --tours 0 --interactions 6 --activities $ACTS \
      --seed 1 --kinds inspect,explore,navigate --workers "$WORKERS" --out "$EXTRA_DATA/val-extra"
  record mine_extra $(( $(stamp) - t ))
fi
if { [ "$RECIPE" = v7 ] || [ "$RECIPE" = v8 ]; } && [ -z "${SKIP_MINE:-}" ]; then  # the search clips: look round the room, always turning left
  t=$(stamp)
  $PY -m lime_sim.cli.main mine --split train --offset 1100 --scenes 600 --tours 0 --interactions 6 --activities look_around \
      --seed 2 --kinds find --workers "$WORKERS" --out "$SEARCH_DATA/train-search"
  $PY -m lime_sim.cli.main mine --split val --offset 200 --scenes 40 --tours 0 --interactions 6 --activities look_around \
      --seed 2 --kinds find --workers "$WORKERS" --out "$SEARCH_DATA/val-search"
  record mine_search $(( $(stamp) - t ))
fi

if { [ "$RECIPE" = v8 ] || [ "$RECIPE" = v9 ] || [ "$RECIPE" = v10 ] || [ "$RECIPE" = v11 ]; } && [ -z "${SKIP_MINE:-}" ]; then  # the walks to objects, and the replay of the v7 mix
  t=$(stamp)
  $PY -m lime_sim.cli.main mine --split train --offset 1800 --scenes 500 --tours 0 --interactions 4 --activities walk_to \
      --seed 3 --kinds navigate --workers "$WORKERS" --out "$WALK_DATA/train-walk"
  $PY -m lime_sim.cli.main mine --split val --offset 300 --scenes 40 --tours 0 --interactions 4 --activities walk_to \
      --seed 3 --kinds navigate --workers "$WORKERS" --out "$WALK_DATA/val-walk"
  record mine_walk $(( $(stamp) - t ))
  t=$(stamp)
  $PY -m lime_sim.cli.main mine --split train --scenes 150 --workers "$WORKERS" --out "$REPLAY_DATA/train-base"
  $PY -m lime_sim.cli.main mine --split val --scenes 20 --workers "$WORKERS" --out "$REPLAY_DATA/val-base"
  $PY -m lime_sim.cli.main mine --split train --offset 500 --scenes 150 --tours 0 --interactions 6 \
      --activities look_down,walk_behind,look_down,walk_behind,approach --seed 1 --kinds inspect,explore,navigate \
      --workers "$WORKERS" --out "$REPLAY_DATA/train-extra"
  $PY -m lime_sim.cli.main mine --split train --offset 1100 --scenes 150 --tours 0 --interactions 6 --activities look_around \
      --seed 2 --kinds find --workers "$WORKERS" --out "$REPLAY_DATA/train-search"
  record mine_replay $(( $(stamp) - t ))
fi

if [ -n "${WAIT_FOR:-}" ]; then  # optional gate (a file whose presence starts training)
  while [ ! -e "$WAIT_FOR" ]; do sleep 10; done
fi

t=$(stamp)
RESUME=""
[ -f "$CKPT/train_state/state.json" ] && RESUME="--resume"
$PY -m lime_sim.cli.main train --data "$DATA/train" --val-data "$DATA/val" --out "$CKPT" \
    --steps "$STEPS" --max-minutes "$MAX_MINUTES" --threads "$THREADS" --noise-draws "${NOISE_DRAWS:-4}" --pose-grad \
    --gain-noise "${GAIN_NOISE:-0.1}" $RECIPE_FLAGS ${EXTRA:-} $RESUME
record train $(( $(stamp) - t ))
FINAL="$CKPT"
if [ "$RECIPE" = v5 ] || [ "$RECIPE" = v6 ] || [ "$RECIPE" = v7 ] || [ "$RECIPE" = v8 ] || [ "$RECIPE" = v9 ] || [ "$RECIPE" = v10 ] || [ "$RECIPE" = v11 ]; then  # stage 2: the pointer frame, warm-started from stage 1
  t=$(stamp)
  RESUME2=""
  [ -f "$CKPT2/train_state/state.json" ] && RESUME2="--resume"
  $PY -m lime_sim.cli.main train --data "$DATA/train" --val-data "$DATA/val" --out "$CKPT2" --init-from "$CKPT" \
      --steps "$STEPS2" --max-minutes "$MAX_MINUTES" --lr 5e-4 --threads "$THREADS" --noise-draws "${NOISE_DRAWS:-4}" --pose-grad \
      --gain-noise "${GAIN_NOISE:-0.1}" --pointer-frame ${EXTRA:-} $RESUME2
  record train_stage2 $(( $(stamp) - t ))
  # the sampler's noise scale was chosen on the val set of the benchmark recipe (see the training report)
  $PY -m lime_sim.cli.main policy sampling "$CKPT2" --noise-scale "${NOISE_SCALE:-0.3}" \
      --why "${NOISE_WHY:-chosen on val (lime-bench-v2-val and the val probe), see TRAINING_REPORT.md}"
  FINAL="$CKPT2"
fi
later_stage() {  # TIMING_KEY OUT INIT STEPS DATA VAL WHY: a stage at lr 3e-4 warm-started from INIT, then the sampling temperature
  local t resume=""
  t=$(stamp)
  [ -f "$2/train_state/state.json" ] && resume="--resume"
  $PY -m lime_sim.cli.main train --data "$5" --val-data "$6" \
      --out "$2" --init-from "$3" --steps "$4" --max-minutes "$MAX_MINUTES" --lr 3e-4 --threads "$THREADS" \
      --noise-draws "${NOISE_DRAWS:-4}" --pose-grad --gain-noise "${GAIN_NOISE:-0.1}" --pointer-frame ${EXTRA:-} $resume
  record "$1" $(( $(stamp) - t ))
  $PY -m lime_sim.cli.main policy sampling "$2" --noise-scale "${NOISE_SCALE:-0.3}" \
      --why "${NOISE_WHY:-chosen on val (lime-bench-v2-val and the val probe) for v5, $7; see TRAINING_REPORT.md}"
}
S3DATA="$DATA/train,$EXTRA_DATA/train-extra"; S3VAL="$DATA/val,$EXTRA_DATA/val-extra"
if [ "$RECIPE" = v7 ] || [ "$RECIPE" = v8 ] || [ "$RECIPE" = v9 ] || [ "$RECIPE" = v10 ] || [ "$RECIPE" = v11 ]; then
  S3DATA="$S3DATA,$SEARCH_DATA/train-search"; S3VAL="$S3VAL,$SEARCH_DATA/val-search"
fi
if [ "$RECIPE" = v6 ] || [ "$RECIPE" = v7 ] || [ "$RECIPE" = v8 ] || [ "$RECIPE" = v9 ] || [ "$RECIPE" = v10 ] || [ "$RECIPE" = v11 ]; then  # stage 3: the standard and the supplementary data together, from stage 2
  later_stage train_stage3 "$CKPT3" "$CKPT2" "$STEPS3" "$S3DATA" "$S3VAL" "kept for v6 and v7"
  FINAL="$CKPT3"
fi
if [ "$RECIPE" = v8 ] || [ "$RECIPE" = v9 ] || [ "$RECIPE" = v10 ] || [ "$RECIPE" = v11 ]; then  # stage 4: the walks to objects with the replay of the v7 mix, from stage 3
  S4DATA="$WALK_DATA/train-walk,$REPLAY_DATA/train-base,$REPLAY_DATA/train-extra,$REPLAY_DATA/train-search"
  S4VAL="$WALK_DATA/val-walk,$REPLAY_DATA/val-base"
  later_stage train_stage4 "$CKPT4" "$CKPT3" "$STEPS4" "$S4DATA" "$S4VAL" "kept for v6 to v8"
  FINAL="$CKPT4"
fi
if [ "$RECIPE" = v9 ] || [ "$RECIPE" = v10 ] || [ "$RECIPE" = v11 ]; then  # DAgger: the last checkpoint's navigation rollouts on train scenes, mined and trained on
  OFFSETS=(2400 3100); EPISODES=(240 200)  # train seeds 3400-4027 and 4100-4600 (the mined datasets hold 1000-3300)
  ROLL=""
  for r in $(seq 1 "$DAGGER_ROUNDS"); do
    t=$(stamp)
    if [ -f "$DAGGER_DATA/roll$r/lime/config.yaml" ]; then
      $PY -m lime_sim.cli.main navigate --resume "$DAGGER_DATA/roll$r" --workers "$WORKERS" --quiet
    else
      $PY -m lime_sim.cli.main navigate --episodes "${EPISODES[$((r - 1))]}" --policy lime --seed $((10 + r)) --small \
          --workers "$WORKERS" --split train --split-offset "${OFFSETS[$((r - 1))]}" --ckpt "$FINAL" \
          --out "$DAGGER_DATA/roll$r" --quiet
    fi
    $PY -m lime_sim.cli.main mine --rollouts "$DAGGER_DATA/roll$r" --out "$DAGGER_DATA/train-roll$r" \
        --workers "$WORKERS" --seed $((4 + r)) --kinds navigate
    record "dagger_rollouts$r" $(( $(stamp) - t ))
    ROLL="$ROLL$DAGGER_DATA/train-roll$r,"
    # every round's rollouts, the newest twice, beside the walks and the replay
    later_stage "train_dagger$r" "runs/lime-v9-r$r" "$FINAL" "$STEPS5" "$ROLL$DAGGER_DATA/train-roll$r,$S4DATA" "$S4VAL" \
        "kept for v6 to v9"
    FINAL="runs/lime-v9-r$r"
  done
fi
if [ "$RECIPE" = v10 ] || [ "$RECIPE" = v11 ]; then  # arrivals: every navigation source mined again, a third round of v9's rollouts, a stage; round 4
  ROLL=""
  for r in $(seq 1 "$DAGGER_ROUNDS"); do
    $PY -m lime_sim.cli.main mine --rollouts "$DAGGER_DATA/roll$r" --out "$ARRIVE_DATA/train-roll$r" \
        --workers "$WORKERS" --seed $((4 + r)) --kinds navigate
    ROLL="$ROLL$ARRIVE_DATA/train-roll$r,"
  done
  dagger_round() {  # N CKPT EPISODES OFFSET: rollouts of CKPT on train scenes, mined into ARRIVE_DATA/train-rollN
    local t
    t=$(stamp)
    if [ -f "$ARRIVE_DATA/roll$1/lime/config.yaml" ]; then
      $PY -m lime_sim.cli.main navigate --resume "$ARRIVE_DATA/roll$1" --workers "$WORKERS" --quiet
    else
      $PY -m lime_sim.cli.main navigate --episodes "$3" --policy lime --seed $((10 + $1)) --small --workers "$WORKERS" \
          --split train --split-offset "$4" --ckpt "$2" --out "$ARRIVE_DATA/roll$1" --quiet
    fi
    $PY -m lime_sim.cli.main mine --rollouts "$ARRIVE_DATA/roll$1" --out "$ARRIVE_DATA/train-roll$1" \
        --workers "$WORKERS" --seed $((4 + $1)) --kinds navigate
    record "dagger_rollouts$1" $(( $(stamp) - t ))
  }
  R3=$((DAGGER_ROUNDS + 1)); R4=$((DAGGER_ROUNDS + 2))
  dagger_round "$R3" "$FINAL" 220 600
  t=$(stamp)
  $PY -m lime_sim.cli.main mine --split train --offset 1800 --scenes 500 --tours 0 --interactions 4 --activities walk_to \
      --seed 3 --kinds navigate --workers "$WORKERS" --out "$ARRIVE_DATA/train-walk"
  $PY -m lime_sim.cli.main mine --split val --offset 300 --scenes 40 --tours 0 --interactions 4 --activities walk_to \
      --seed 3 --kinds navigate --workers "$WORKERS" --out "$ARRIVE_DATA/val-walk"
  record mine_walk_arrive $(( $(stamp) - t ))
  S4DATA="$ARRIVE_DATA/train-walk,$REPLAY_DATA/train-base,$REPLAY_DATA/train-extra,$REPLAY_DATA/train-search"
  S4VAL="$ARRIVE_DATA/val-walk,$REPLAY_DATA/val-base"
  ROLL="$ROLL$ARRIVE_DATA/train-roll$R3,"
  later_stage train_arrive "runs/lime-v10a" "$FINAL" "$STEPS5" "$ROLL$ARRIVE_DATA/train-roll$R3,$S4DATA" "$S4VAL" "kept for v6 to v10"
  FINAL="runs/lime-v10a"
  dagger_round "$R4" "$FINAL" 200 1300
  EXTRA="${EXTRA:-} --paraphrase $PARAPHRASE"
  later_stage "train_dagger$R4" "runs/lime-v10b" "$FINAL" "$STEPS5" "$ROLL$ARRIVE_DATA/train-roll$R4,$ARRIVE_DATA/train-roll$R4,$S4DATA" \
      "$S4VAL" "kept for v6 to v10"
  FINAL="runs/lime-v10b"
  ROLL="$ROLL$ARRIVE_DATA/train-roll$R4,"
  R5=$((DAGGER_ROUNDS + 3))  # a fifth round: 150 episodes at offset 2000, a shorter stage (STEPS6, 1200)
  dagger_round "$R5" "$FINAL" 150 2000
  later_stage "train_dagger$R5" "runs/lime-v10" "$FINAL" "${STEPS6:-1200}" "$ROLL$ARRIVE_DATA/train-roll$R5,$ARRIVE_DATA/train-roll$R5,$S4DATA" \
      "$S4VAL" "kept for v6 to v10"
  FINAL="runs/lime-v10"
fi
if [ "$RECIPE" = v11 ]; then  # two more rounds, rolled out with explore_then_mean, pairs reaching 3-7 frames along the way
  v11_round() {  # N CKPT EPISODES OFFSET: rollouts of CKPT (explore_then_mean) mined with --rollout-gap 3:7
    local t
    t=$(stamp)
    if [ -f "$ROUND_DATA/roll$1/lime/config.yaml" ]; then
      $PY -m lime_sim.cli.main navigate --resume "$ROUND_DATA/roll$1" --workers "$WORKERS" --quiet
    else
      $PY -m lime_sim.cli.main navigate --episodes "$3" --policy lime --strategy explore_then_mean --seed $((10 + $1)) \
          --small --workers "$WORKERS" --split train --split-offset "$4" --ckpt "$2" --out "$ROUND_DATA/roll$1" --quiet
    fi
    $PY -m lime_sim.cli.main mine --rollouts "$ROUND_DATA/roll$1" --out "$ROUND_DATA/train-roll$1" \
        --workers "$WORKERS" --seed $((4 + $1)) --kinds navigate --rollout-gap 3:7
    record "dagger_rollouts$1" $(( $(stamp) - t ))
  }
  v11_round 6 "$FINAL" 200 3200
  later_stage train_dagger6 "runs/lime-v15" "$FINAL" "$STEPS5" "$ROUND_DATA/train-roll6,$ROUND_DATA/train-roll6,$S4DATA" \
      "$S4VAL" "kept for v6 to v11"
  FINAL="runs/lime-v15"
  v11_round 7 "$FINAL" 150 2650
  later_stage train_dagger7 "runs/lime-v16" "$FINAL" "${STEPS6:-1200}" \
      "$ROUND_DATA/train-roll6,$ROUND_DATA/train-roll7,$ROUND_DATA/train-roll7,$S4DATA" "$S4VAL" "kept for v6 to v11"
  FINAL="runs/lime-v16"
fi
[ -z "$SHIP" ] && { echo "trained: $CKPT (SHIP empty: not shipped)"; exit 0; }

mkdir -p "$SHIP"
cp "$FINAL/config.json" "$FINAL/model.safetensors" "$SHIP/"
cp "$FINAL/curves.png" "$SHIP/curves.png"
cp "$DATA/train/plots/balance.png" "$SHIP/dataset_balance.png"
# the grounding probes on 40 val starts (the report's probe table reads $FINAL/probe.json)
$PY -m lime_sim.cli.main policy probe "$FINAL" --out "$FINAL" --no-progress
cp "$FINAL/probe.json" "$SHIP/probe.json"
PREV=""
[ "$FINAL" != "$CKPT" ] && PREV="--previous $CKPT"
{ [ "$RECIPE" = v6 ] || [ "$RECIPE" = v7 ]; } && PREV="--previous $CKPT --previous $CKPT2"
[ "$RECIPE" = v8 ] && PREV="--previous $CKPT --previous $CKPT2 --previous $CKPT3"
[ "$RECIPE" = v9 ] && PREV="--previous $CKPT3 --previous $CKPT4"
[ "$RECIPE" = v10 ] && PREV="--previous runs/lime-v10a --previous runs/lime-v10b"
[ "$RECIPE" = v11 ] && PREV="--previous runs/lime-v10 --previous runs/lime-v15"
RDATA="$DATA/train"; RVAL="$DATA/val"
{ [ "$RECIPE" = v6 ] || [ "$RECIPE" = v7 ]; } && RDATA="$S3DATA" && RVAL="$S3VAL"
{ [ "$RECIPE" = v8 ] || [ "$RECIPE" = v9 ] || [ "$RECIPE" = v10 ] || [ "$RECIPE" = v11 ]; } && RDATA="$S4DATA" && RVAL="$S4VAL"
$PY -m lime_sim.cli.main train-report "$FINAL" --data "$RDATA" --val-data "$RVAL" \
    --timings "$TIMINGS" --out "$SHIP/TRAINING_REPORT.md" $PREV
echo "shipped: $SHIP"
