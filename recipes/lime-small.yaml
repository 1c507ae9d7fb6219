# The recipe of the shipped checkpoint lime_sim/checkpoints/lime-small (LIME-small v12), stage by stage.
#
#   lime-sim train recipe recipes/lime-small.yaml --dry-run            # every command with its expected minutes
#   lime-sim train recipe recipes/lime-small.yaml --workdir W          # run it (resumable: run again to continue)
#   lime-sim train recipe recipes/lime-small.yaml --workdir W --ship lime_sim/checkpoints/lime-small
#
# Lineage: v3 (stage 1, grounded), v5 (pointer frame), v7 (views from above/behind, search clips), v8 (walks to
# objects), v9 (two DAgger rounds on its own navigation), v10 (arrivals, rounds 3-5, paraphrases), v11 (rounds 6-7
# rolled out with explore_then_mean, pairs 3-7 frames along the way), v12 (round 8: the pointer taught down to 0.04 % of
# the frame, a fresh replay and 40 more rollouts). Expected minutes are those measured for each
# stage on the 2-core reference machine (the checkpoints' training reports); about 8.5 hours in all. Mining, rollouts
# and training are deterministic for a seed, but the shipped weights were made stage by stage over several versions
# of the code: a run of this recipe with today's code makes a checkpoint of the same recipe, not the same bytes.
# Every dataset, rollout and checkpoint lives under the workdir; nothing is read from elsewhere.
format: lime_sim.recipe/1
name: lime-small
description: LIME-small v12, the default checkpoint of every command
final: ckpt/round8
stages:
- name: mine-train
  minutes: 15
  run: mine --split train --scenes 500 --workers {workers} --out {workdir}/data/train
  done: data/train/stats.json
- name: mine-val
  minutes: 4
  run: mine --split val --scenes 40 --workers {workers} --out {workdir}/data/val
  done: data/val/stats.json
- name: mine-extra-train
  minutes: 6
  run: mine --split train --offset 500 --scenes 600 --tours 0 --interactions 6 --activities look_down,walk_behind,look_down,walk_behind,approach --seed 1 --kinds inspect,explore,navigate --workers {workers}
    --out {workdir}/data/train-extra
  done: data/train-extra/stats.json
  note: views from above and from behind
- name: mine-extra-val
  minutes: 1
  run: mine --split val --offset 100 --scenes 60 --tours 0 --interactions 6 --activities look_down,walk_behind,look_down,walk_behind,approach --seed 1 --kinds inspect,explore,navigate --workers {workers}
    --out {workdir}/data/val-extra
  done: data/val-extra/stats.json
- name: mine-search-train
  minutes: 8
  run: mine --split train --offset 1100 --scenes 600 --tours 0 --interactions 6 --activities look_around --seed 2 --kinds find --workers {workers} --out {workdir}/data/train-search
  done: data/train-search/stats.json
  note: look round the room, always turning left
- name: mine-search-val
  minutes: 1
  run: mine --split val --offset 200 --scenes 40 --tours 0 --interactions 6 --activities look_around --seed 2 --kinds find --workers {workers} --out {workdir}/data/val-search
  done: data/val-search/stats.json
- name: mine-walk-train
  minutes: 18
  run: mine --split train --offset 1800 --scenes 500 --tours 0 --interactions 4 --activities walk_to --seed 3 --kinds navigate --workers {workers} --out {workdir}/data/train-walk
  done: data/train-walk/stats.json
  note: walks to objects that arrive where the navigation judge calls the object reached
- name: mine-walk-val
  minutes: 2
  run: mine --split val --offset 300 --scenes 40 --tours 0 --interactions 4 --activities walk_to --seed 3 --kinds navigate --workers {workers} --out {workdir}/data/val-walk
  done: data/val-walk/stats.json
- name: mine-replay-base
  minutes: 5
  run: mine --split train --scenes 150 --workers {workers} --out {workdir}/data/replay-base
  done: data/replay-base/stats.json
  note: a replay of the first stages' mix beside the walks
- name: mine-replay-val
  minutes: 1
  run: mine --split val --scenes 20 --workers {workers} --out {workdir}/data/replay-val
  done: data/replay-val/stats.json
- name: mine-replay-extra
  minutes: 2
  run: mine --split train --offset 500 --scenes 150 --tours 0 --interactions 6 --activities look_down,walk_behind,look_down,walk_behind,approach --seed 1 --kinds inspect,explore,navigate --workers {workers}
    --out {workdir}/data/replay-extra
  done: data/replay-extra/stats.json
- name: mine-replay-search
  minutes: 2
  run: mine --split train --offset 1100 --scenes 150 --tours 0 --interactions 6 --activities look_around --seed 2 --kinds find --workers {workers} --out {workdir}/data/replay-search
  done: data/replay-search/stats.json
- name: stage1-grounded
  minutes: 69
  run: train --data {workdir}/data/train --val-data {workdir}/data/val --out {workdir}/ckpt/stage1 --steps 3600 --max-minutes 110 --threads {threads} --noise-draws 4 --pose-grad --gain-noise 0.1 --mirror
    0 --no-global-pointer
  done: ckpt/stage1/eval.json
  resume_if: ckpt/stage1/train_state/state.json
  resume_args: --resume
  note: 'v3: the grounded model'
- name: stage2-pointer-frame
  minutes: 20
  run: train --data {workdir}/data/train --val-data {workdir}/data/val --out {workdir}/ckpt/stage2 --init-from {workdir}/ckpt/stage1 --steps 1500 --max-minutes 110 --lr 5e-4 --threads {threads} --noise-draws
    4 --pose-grad --gain-noise 0.1 --pointer-frame
  done: ckpt/stage2/eval.json
  resume_if: ckpt/stage2/train_state/state.json
  resume_args: --resume
  note: 'v5: the pose head in the pointer frame'
- name: stage2-sampling
  minutes: 0.1
  run: policy sampling {workdir}/ckpt/stage2 --noise-scale 0.3 --why "the sampler's temperature, chosen on val (lime-bench-v2-val and the val probe) for v5 and kept since"
- name: stage3-views-search
  minutes: 17
  run: train --data {workdir}/data/train,{workdir}/data/train-extra,{workdir}/data/train-search --val-data {workdir}/data/val,{workdir}/data/val-extra,{workdir}/data/val-search --out {workdir}/ckpt/stage3
    --init-from {workdir}/ckpt/stage2 --steps 1500 --max-minutes 110 --lr 3e-4 --threads {threads} --noise-draws 4 --pose-grad --gain-noise 0.1 --pointer-frame
  done: ckpt/stage3/eval.json
  resume_if: ckpt/stage3/train_state/state.json
  resume_args: --resume
  note: 'v7: views from above and behind, search clips'
- name: stage3-sampling
  minutes: 0.1
  run: policy sampling {workdir}/ckpt/stage3 --noise-scale 0.3 --why "the sampler's temperature, chosen on val (lime-bench-v2-val and the val probe) for v5 and kept since"
- name: stage4-walks
  minutes: 18
  run: train --data {workdir}/data/train-walk,{workdir}/data/replay-base,{workdir}/data/replay-extra,{workdir}/data/replay-search --val-data {workdir}/data/val-walk,{workdir}/data/replay-val --out {workdir}/ckpt/stage4
    --init-from {workdir}/ckpt/stage3 --steps 1500 --max-minutes 110 --lr 3e-4 --threads {threads} --noise-draws 4 --pose-grad --gain-noise 0.1 --pointer-frame
  done: ckpt/stage4/eval.json
  resume_if: ckpt/stage4/train_state/state.json
  resume_args: --resume
  note: 'v8: walks to objects'
- name: stage4-sampling
  minutes: 0.1
  run: policy sampling {workdir}/ckpt/stage4 --noise-scale 0.3 --why "the sampler's temperature, chosen on val (lime-bench-v2-val and the val probe) for v5 and kept since"
- name: round1-rollouts
  minutes: 18
  run: navigate --episodes 240 --policy lime --ckpt {workdir}/ckpt/stage4 --strategy mean --stop judge --seed 11 --small --split train --split-offset 2400 --workers {workers} --quiet --out {workdir}/rollouts/roll1
  done: rollouts/roll1/navigation_table.yaml
  resume_if: rollouts/roll1/lime/config.yaml
  resume: navigate --resume {workdir}/rollouts/roll1 --workers {workers} --quiet
- name: round1-mine
  minutes: 4
  run: mine --rollouts {workdir}/rollouts/roll1 --seed 5 --kinds navigate --workers {workers} --out {workdir}/data/train-roll1
  done: data/train-roll1/stats.json
- name: round1-train
  minutes: 16
  run: train --data {workdir}/data/train-roll1,{workdir}/data/train-roll1,{workdir}/data/train-walk,{workdir}/data/replay-base,{workdir}/data/replay-extra,{workdir}/data/replay-search --val-data {workdir}/data/val-walk,{workdir}/data/replay-val
    --out {workdir}/ckpt/round1 --init-from {workdir}/ckpt/stage4 --steps 1500 --max-minutes 110 --lr 3e-4 --threads {threads} --noise-draws 4 --pose-grad --gain-noise 0.1 --pointer-frame
  done: ckpt/round1/eval.json
  resume_if: ckpt/round1/train_state/state.json
  resume_args: --resume
  note: 'v9: DAgger on its own navigation'
- name: round1-sampling
  minutes: 0.1
  run: policy sampling {workdir}/ckpt/round1 --noise-scale 0.3 --why "the sampler's temperature, chosen on val (lime-bench-v2-val and the val probe) for v5 and kept since"
- name: round2-rollouts
  minutes: 18
  run: navigate --episodes 200 --policy lime --ckpt {workdir}/ckpt/round1 --strategy mean --stop judge --seed 12 --small --split train --split-offset 3100 --workers {workers} --quiet --out {workdir}/rollouts/roll2
  done: rollouts/roll2/navigation_table.yaml
  resume_if: rollouts/roll2/lime/config.yaml
  resume: navigate --resume {workdir}/rollouts/roll2 --workers {workers} --quiet
- name: round2-mine
  minutes: 4
  run: mine --rollouts {workdir}/rollouts/roll2 --seed 6 --kinds navigate --workers {workers} --out {workdir}/data/train-roll2
  done: data/train-roll2/stats.json
- name: round2-train
  minutes: 16
  run: train --data {workdir}/data/train-roll1,{workdir}/data/train-roll2,{workdir}/data/train-roll2,{workdir}/data/train-walk,{workdir}/data/replay-base,{workdir}/data/replay-extra,{workdir}/data/replay-search
    --val-data {workdir}/data/val-walk,{workdir}/data/replay-val --out {workdir}/ckpt/round2 --init-from {workdir}/ckpt/round1 --steps 1500 --max-minutes 110 --lr 3e-4 --threads {threads} --noise-draws
    4 --pose-grad --gain-noise 0.1 --pointer-frame
  done: ckpt/round2/eval.json
  resume_if: ckpt/round2/train_state/state.json
  resume_args: --resume
  note: 'v9: DAgger on its own navigation'
- name: round2-sampling
  minutes: 0.1
  run: policy sampling {workdir}/ckpt/round2 --noise-scale 0.3 --why "the sampler's temperature, chosen on val (lime-bench-v2-val and the val probe) for v5 and kept since"
- name: round3-rollouts
  minutes: 15
  run: navigate --episodes 220 --policy lime --ckpt {workdir}/ckpt/round2 --strategy mean --stop judge --seed 13 --small --split train --split-offset 600 --workers {workers} --quiet --out {workdir}/rollouts/roll3
  done: rollouts/roll3/navigation_table.yaml
  resume_if: rollouts/roll3/lime/config.yaml
  resume: navigate --resume {workdir}/rollouts/roll3 --workers {workers} --quiet
- name: round3-mine
  minutes: 3
  run: mine --rollouts {workdir}/rollouts/roll3 --seed 7 --kinds navigate --workers {workers} --out {workdir}/data/train-roll3
  done: data/train-roll3/stats.json
- name: round3-train
  minutes: 14
  run: train --data {workdir}/data/train-roll1,{workdir}/data/train-roll2,{workdir}/data/train-roll3,{workdir}/data/train-roll3,{workdir}/data/train-walk,{workdir}/data/replay-base,{workdir}/data/replay-extra,{workdir}/data/replay-search
    --val-data {workdir}/data/val-walk,{workdir}/data/replay-val --out {workdir}/ckpt/round3 --init-from {workdir}/ckpt/round2 --steps 1500 --max-minutes 110 --lr 3e-4 --threads {threads} --noise-draws
    4 --pose-grad --gain-noise 0.1 --pointer-frame
  done: ckpt/round3/eval.json
  resume_if: ckpt/round3/train_state/state.json
  resume_args: --resume
  note: 'v10: arrivals'
- name: round3-sampling
  minutes: 0.1
  run: policy sampling {workdir}/ckpt/round3 --noise-scale 0.3 --why "the sampler's temperature, chosen on val (lime-bench-v2-val and the val probe) for v5 and kept since"
- name: round4-rollouts
  minutes: 15
  run: navigate --episodes 200 --policy lime --ckpt {workdir}/ckpt/round3 --strategy mean --stop judge --seed 14 --small --split train --split-offset 1300 --workers {workers} --quiet --out {workdir}/rollouts/roll4
  done: rollouts/roll4/navigation_table.yaml
  resume_if: rollouts/roll4/lime/config.yaml
  resume: navigate --resume {workdir}/rollouts/roll4 --workers {workers} --quiet
- name: round4-mine
  minutes: 3
  run: mine --rollouts {workdir}/rollouts/roll4 --seed 8 --kinds navigate --workers {workers} --out {workdir}/data/train-roll4
  done: data/train-roll4/stats.json
- name: round4-train
  minutes: 14
  run: train --data {workdir}/data/train-roll1,{workdir}/data/train-roll2,{workdir}/data/train-roll3,{workdir}/data/train-roll4,{workdir}/data/train-roll4,{workdir}/data/train-walk,{workdir}/data/replay-base,{workdir}/data/replay-extra,{workdir}/data/replay-search
    --val-data {workdir}/data/val-walk,{workdir}/data/replay-val --out {workdir}/ckpt/round4 --init-from {workdir}/ckpt/round3 --steps 1500 --max-minutes 110 --lr 3e-4 --threads {threads} --noise-draws
    4 --pose-grad --gain-noise 0.1 --pointer-frame --paraphrase 0.5
  done: ckpt/round4/eval.json
  resume_if: ckpt/round4/train_state/state.json
  resume_args: --resume
  note: 'v10: DAgger with paraphrased intents'
- name: round4-sampling
  minutes: 0.1
  run: policy sampling {workdir}/ckpt/round4 --noise-scale 0.3 --why "the sampler's temperature, chosen on val (lime-bench-v2-val and the val probe) for v5 and kept since"
- name: round5-rollouts
  minutes: 15
  run: navigate --episodes 150 --policy lime --ckpt {workdir}/ckpt/round4 --strategy mean --stop judge --seed 15 --small --split train --split-offset 2000 --workers {workers} --quiet --out {workdir}/rollouts/roll5
  done: rollouts/roll5/navigation_table.yaml
  resume_if: rollouts/roll5/lime/config.yaml
  resume: navigate --resume {workdir}/rollouts/roll5 --workers {workers} --quiet
- name: round5-mine
  minutes: 3
  run: mine --rollouts {workdir}/rollouts/roll5 --seed 9 --kinds navigate --workers {workers} --out {workdir}/data/train-roll5
  done: data/train-roll5/stats.json
- name: round5-train
  minutes: 12
  run: train --data {workdir}/data/train-roll1,{workdir}/data/train-roll2,{workdir}/data/train-roll3,{workdir}/data/train-roll4,{workdir}/data/train-roll5,{workdir}/data/train-roll5,{workdir}/data/train-walk,{workdir}/data/replay-base,{workdir}/data/replay-extra,{workdir}/data/replay-search
    --val-data {workdir}/data/val-walk,{workdir}/data/replay-val --out {workdir}/ckpt/round5 --init-from {workdir}/ckpt/round4 --steps 1200 --max-minutes 110 --lr 3e-4 --threads {threads} --noise-draws
    4 --pose-grad --gain-noise 0.1 --pointer-frame --paraphrase 0.5
  done: ckpt/round5/eval.json
  resume_if: ckpt/round5/train_state/state.json
  resume_args: --resume
  note: 'v10: DAgger with paraphrased intents'
- name: round5-sampling
  minutes: 0.1
  run: policy sampling {workdir}/ckpt/round5 --noise-scale 0.3 --why "the sampler's temperature, chosen on val (lime-bench-v2-val and the val probe) for v5 and kept since"
- name: round6-rollouts
  minutes: 17
  run: navigate --episodes 200 --policy lime --ckpt {workdir}/ckpt/round5 --strategy explore_then_mean --stop judge --seed 16 --small --split train --split-offset 3200 --workers {workers} --quiet --out
    {workdir}/rollouts/roll6
  done: rollouts/roll6/navigation_table.yaml
  resume_if: rollouts/roll6/lime/config.yaml
  resume: navigate --resume {workdir}/rollouts/roll6 --workers {workers} --quiet
- name: round6-mine
  minutes: 2
  run: mine --rollouts {workdir}/rollouts/roll6 --seed 10 --kinds navigate --rollout-gap 3:7 --workers {workers} --out {workdir}/data/train-roll6
  done: data/train-roll6/stats.json
- name: round6-train
  minutes: 17
  run: train --data {workdir}/data/train-roll6,{workdir}/data/train-roll6,{workdir}/data/train-walk,{workdir}/data/replay-base,{workdir}/data/replay-extra,{workdir}/data/replay-search --val-data {workdir}/data/val-walk,{workdir}/data/replay-val
    --out {workdir}/ckpt/round6 --init-from {workdir}/ckpt/round5 --steps 1500 --max-minutes 110 --lr 3e-4 --threads {threads} --noise-draws 4 --pose-grad --gain-noise 0.1 --pointer-frame --paraphrase 0.5
  done: ckpt/round6/eval.json
  resume_if: ckpt/round6/train_state/state.json
  resume_args: --resume
  note: 'v11: DAgger rolled out with explore_then_mean'
- name: round6-sampling
  minutes: 0.1
  run: policy sampling {workdir}/ckpt/round6 --noise-scale 0.3 --why "the sampler's temperature, chosen on val (lime-bench-v2-val and the val probe) for v5 and kept since"
- name: round7-rollouts
  minutes: 17
  run: navigate --episodes 150 --policy lime --ckpt {workdir}/ckpt/round6 --strategy explore_then_mean --stop judge --seed 17 --small --split train --split-offset 2650 --workers {workers} --quiet --out
    {workdir}/rollouts/roll7
  done: rollouts/roll7/navigation_table.yaml
  resume_if: rollouts/roll7/lime/config.yaml
  resume: navigate --resume {workdir}/rollouts/roll7 --workers {workers} --quiet
- name: round7-mine
  minutes: 2
  run: mine --rollouts {workdir}/rollouts/roll7 --seed 11 --kinds navigate --rollout-gap 3:7 --workers {workers} --out {workdir}/data/train-roll7
  done: data/train-roll7/stats.json
- name: round7-train
  minutes: 17
  run: train --data {workdir}/data/train-roll6,{workdir}/data/train-roll7,{workdir}/data/train-roll7,{workdir}/data/train-walk,{workdir}/data/replay-base,{workdir}/data/replay-extra,{workdir}/data/replay-search
    --val-data {workdir}/data/val-walk,{workdir}/data/replay-val --out {workdir}/ckpt/round7 --init-from {workdir}/ckpt/round6 --steps 1200 --max-minutes 110 --lr 3e-4 --threads {threads} --noise-draws
    4 --pose-grad --gain-noise 0.1 --pointer-frame --paraphrase 0.5
  done: ckpt/round7/eval.json
  resume_if: ckpt/round7/train_state/state.json
  resume_args: --resume
  note: 'v11: DAgger rolled out with explore_then_mean'
- name: round7-sampling
  minutes: 0.1
  run: policy sampling {workdir}/ckpt/round7 --noise-scale 0.3 --why "the sampler's temperature, chosen on val (lime-bench-v2-val and the val probe) for v5 and kept since"
- name: mine-round8-base
  minutes: 6
  run: mine --split train --offset 3500 --scenes 150 --workers {workers} --out {workdir}/data/round8-base
  done: data/round8-base/stats.json
  note: 'v12: a fresh replay of the first stages'' mix (scenes no earlier stage used)'
- name: mine-round8-extra
  minutes: 3
  run: mine --split train --offset 3650 --scenes 150 --tours 0 --interactions 6 --activities look_down,walk_behind,look_down,walk_behind,approach --seed 1 --kinds inspect,explore,navigate --workers {workers}
    --out {workdir}/data/round8-extra
  done: data/round8-extra/stats.json
- name: mine-round8-search
  minutes: 3
  run: mine --split train --offset 3800 --scenes 150 --tours 0 --interactions 6 --activities look_around --seed 2 --kinds find --workers {workers} --out {workdir}/data/round8-search
  done: data/round8-search/stats.json
- name: mine-round8-walk
  minutes: 12
  run: mine --split train --offset 1800 --scenes 250 --tours 0 --interactions 4 --activities walk_to --seed 3 --kinds navigate --workers {workers} --out {workdir}/data/round8-walk
  done: data/round8-walk/stats.json
- name: round8-rollouts
  minutes: 25
  run: navigate --episodes 40 --policy lime --ckpt {workdir}/ckpt/round7 --strategy explore_then_mean --stop judge --seed 18 --small --split train --split-offset 3400 --workers {workers} --quiet --out
    {workdir}/rollouts/roll8
  done: rollouts/roll8/navigation_table.yaml
  resume_if: rollouts/roll8/lime/config.yaml
  resume: navigate --resume {workdir}/rollouts/roll8 --workers {workers} --quiet
- name: round8-mine
  minutes: 2
  run: mine --rollouts {workdir}/rollouts/roll8 --seed 12 --kinds navigate --rollout-gap 3:7 --workers {workers} --out {workdir}/data/train-roll8
  done: data/train-roll8/stats.json
- name: round8-train
  minutes: 25
  run: train --data {workdir}/data/train-roll8,{workdir}/data/train-roll8,{workdir}/data/round8-walk,{workdir}/data/round8-base,{workdir}/data/round8-extra,{workdir}/data/round8-search
    --val-data {workdir}/data/val-walk,{workdir}/data/replay-val --out {workdir}/ckpt/round8 --init-from {workdir}/ckpt/round7 --steps 1300 --max-minutes 40 --lr 3e-4 --threads {threads} --noise-draws
    4 --pose-grad --gain-noise 0.1 --pointer-frame --paraphrase 0.5 --pointer-min-frac 0.0004
  done: ckpt/round8/eval.json
  resume_if: ckpt/round8/train_state/state.json
  resume_args: --resume
  note: 'v12: the pointer taught down to 0.04 % of the frame (the labeller''s absent line), DAgger round 8'
- name: round8-sampling
  minutes: 0.1
  run: policy sampling {workdir}/ckpt/round8 --noise-scale 0.3 --why "the sampler's temperature, chosen on val (lime-bench-v2-val and the val probe) for v5 and kept since"
- name: probe
  minutes: 3
  run: policy probe {workdir}/ckpt/round8 --out {workdir}/ckpt/round8 --no-progress
  done: ckpt/round8/probe.json
- name: report
  minutes: 1
  run: train-report {workdir}/ckpt/round8 --data {workdir}/data/train-roll8,{workdir}/data/train-roll8,{workdir}/data/round8-walk,{workdir}/data/round8-base,{workdir}/data/round8-extra,{workdir}/data/round8-search
    --val-data {workdir}/data/val-walk,{workdir}/data/replay-val --timings {workdir}/timings.json --recipe {recipe} --previous {workdir}/ckpt/round6 --previous {workdir}/ckpt/round7
  done: ckpt/round8/TRAINING_REPORT.md
