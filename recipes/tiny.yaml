# A tiny recipe that runs end to end in about a minute: one train and one val scene, a 20-step training run on
# a narrow backbone, the sampling temperature, the report. It exercises every kind of stage the shipped recipe
# uses (mine, train, policy sampling, train-report); the checkpoint it makes loads but is not a useful policy.
format: lime_sim.recipe/1
name: tiny
description: the recipe machinery end to end on one scene (a test, not a model)
final: ckpt/tiny
stages:
  - name: mine-train
    minutes: 0.3
    run: mine --split train --scenes 1 --tours 0 --interactions 2 --width 96 --height 54 --workers 1 --quiet --out {workdir}/data/train
    done: data/train/stats.json
  - name: mine-val
    minutes: 0.3
    run: mine --split val --scenes 1 --tours 0 --interactions 2 --width 96 --height 54 --workers 1 --quiet --out {workdir}/data/val
    done: data/val/stats.json
  - name: train
    minutes: 0.3
    run: train --data {workdir}/data/train --val-data {workdir}/data/val --out {workdir}/ckpt/tiny --steps 6 --batch-size 4 --width 64 --depth 2 --threads {threads} --no-eval --pose-grad
    done: ckpt/tiny/eval.json
    resume_if: ckpt/tiny/train_state/state.json
    resume_args: --resume
  - name: sampling
    minutes: 0.1
    run: policy sampling {workdir}/ckpt/tiny --noise-scale 0.3 --why "the temperature of the shipped recipe"
  - name: report
    minutes: 0.1
    run: train-report {workdir}/ckpt/tiny --data {workdir}/data/train --val-data {workdir}/data/val --timings {workdir}/timings.json --recipe {recipe}
    done: ckpt/tiny/TRAINING_REPORT.md
