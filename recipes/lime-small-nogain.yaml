# The recipe of lime_sim/checkpoints/lime-small-nogain: the paper's "w/o gain" ablation (no gain tokens, no gain
# loss) of the first three stages of the default's lineage (v7's data and stages), which `lime-sim evaluate
# --ablations` compares against. Its datasets are the first six of recipes/lime-small.yaml, with the same stage
# names and folders: run both recipes with one --workdir and they are mined once.
#
#   lime-sim train recipe recipes/lime-small-nogain.yaml --workdir W [--ship lime_sim/checkpoints/lime-small-nogain]
format: lime_sim.recipe/1
name: lime-small-nogain
description: the w/o-gain ablation (v7 recipe, --no-gain)
final: ckpt/stage3-nogain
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
- name: stage1-nogain
  minutes: 69
  run: train --data {workdir}/data/train --val-data {workdir}/data/val --out {workdir}/ckpt/stage1-nogain --steps 3600 --max-minutes 110 --threads {threads} --noise-draws 4 --pose-grad --no-gain --mirror
    0 --no-global-pointer
  done: ckpt/stage1-nogain/eval.json
  resume_if: ckpt/stage1-nogain/train_state/state.json
  resume_args: --resume
  note: the v3 stage without gain
- name: stage2-nogain
  minutes: 20
  run: train --data {workdir}/data/train --val-data {workdir}/data/val --out {workdir}/ckpt/stage2-nogain --init-from {workdir}/ckpt/stage1-nogain --steps 1500 --max-minutes 60 --lr 5e-4 --threads {threads}
    --noise-draws 4 --pose-grad --no-gain --pointer-frame
  done: ckpt/stage2-nogain/eval.json
  resume_if: ckpt/stage2-nogain/train_state/state.json
  resume_args: --resume
  note: the pointer-frame stage without gain
- name: stage3-nogain
  minutes: 17
  run: train --data {workdir}/data/train,{workdir}/data/train-extra,{workdir}/data/train-search --val-data {workdir}/data/val,{workdir}/data/val-extra,{workdir}/data/val-search --out {workdir}/ckpt/stage3-nogain
    --init-from {workdir}/ckpt/stage2-nogain --steps 1500 --max-minutes 60 --lr 3e-4 --threads {threads} --noise-draws 4 --pose-grad --no-gain --gain-noise 0.1 --pointer-frame
  done: ckpt/stage3-nogain/eval.json
  resume_if: ckpt/stage3-nogain/train_state/state.json
  resume_args: --resume
  note: the v7 stage without gain
- name: sampling
  minutes: 0.1
  run: policy sampling {workdir}/ckpt/stage3-nogain --noise-scale 0.3 --why "the default's sampling temperature (chosen on val for v5)"
- name: report
  minutes: 1
  run: train-report {workdir}/ckpt/stage3-nogain --data {workdir}/data/train,{workdir}/data/train-extra,{workdir}/data/train-search --val-data {workdir}/data/val,{workdir}/data/val-extra,{workdir}/data/val-search
    --timings {workdir}/timings.json --recipe {recipe} --previous {workdir}/ckpt/stage1-nogain --previous {workdir}/ckpt/stage2-nogain
  done: ckpt/stage3-nogain/TRAINING_REPORT.md
