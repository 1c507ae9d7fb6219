# The category verifier shipped in lime_sim/checkpoints/verifier (lime_sim/policy/verifier.py): crops round pixels of
# views rendered in 600 generated train apartments and 40 val ones (labels from the renderer's segmentation), then a
# small network trained on them. About 40 minutes on the 2-core reference machine; each mining stage is written in
# parts of 25 scenes and resumes where it stopped.
format: lime_sim.recipe/1
name: verifier
description: the category verifier (is the pointed thing an object of the named category?)
final: ckpt/verifier
stages:
  - name: mine-val
    minutes: 1.5
    run: verifier mine --split val --scenes 40 --offset 100 --out {workdir}/data/verifier-val
    done: data/verifier-val/part-0001.npz
  - name: mine-train
    minutes: 9
    run: verifier mine --split train --scenes 300 --offset 0 --out {workdir}/data/verifier-train
    done: data/verifier-train/part-0011.npz
  - name: mine-train2
    minutes: 9
    run: verifier mine --split train --scenes 300 --offset 300 --seed 1 --out {workdir}/data/verifier-train2
    done: data/verifier-train2/part-0011.npz
  - name: train
    minutes: 15
    run: verifier train --data {workdir}/data/verifier-train,{workdir}/data/verifier-train2 --val-data {workdir}/data/verifier-val --out {workdir}/ckpt/verifier --epochs 10 --threads {threads}
    done: ckpt/verifier/config.json
