"""TRAINING_REPORT.md for a trained checkpoint: commands, data, curves, validation numbers, stage times."""

from __future__ import annotations

import json
import os
from pathlib import Path


def _f(v, nd=3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def _pct(v) -> str:
    return "–" if v is None else f"{100 * v:.1f} %"


def _train_cmd(tcfg: dict, init_from: str | None = None) -> str:
    """The ``lime-sim train`` command line that a saved ``train_config.json`` corresponds to (``init_from``:
    the earlier stage's folder, shown instead of the path recorded, which may since hold other weights)."""
    from lime_sim.train.loop import portable_path

    pp = portable_path
    cmd = f"lime-sim train --data {pp(tcfg['data'])} --val-data {pp(tcfg['val_data'])} --out {pp(tcfg['out'])}"
    if tcfg.get("max_minutes"):
        cmd += f" --max-minutes {tcfg['max_minutes']:g}"
    if tcfg.get("steps"):
        cmd += f" --steps {tcfg['steps']}"
    if tcfg.get("epochs"):
        cmd += f" --epochs {tcfg['epochs']:g}"
    cmd += f" --threads {tcfg.get('threads') or 2}"
    if tcfg.get("lr", 1e-3) != 1e-3:
        cmd += f" --lr {tcfg['lr']:g}"
    m = tcfg.get("model", {})
    if m.get("noise_draws"):
        cmd += f" --noise-draws {m['noise_draws']}"
    if m.get("pose_grad"):
        cmd += " --pose-grad"
    if m.get("use_gain") is False:
        cmd += " --no-gain"
    if m.get("gain_input_noise"):
        cmd += f" --gain-noise {m['gain_input_noise']:g}"
    if m.get("lambda_aux") is not None and m["lambda_aux"] != 0.5:
        cmd += f" --lambda-aux {m['lambda_aux']:g}"
    if m.get("pointer_frame"):
        cmd += " --pointer-frame"
    if tcfg.get("mirror"):
        cmd += f" --mirror {tcfg['mirror']:g}"
    if tcfg.get("paraphrase"):
        cmd += f" --paraphrase {tcfg['paraphrase']:g}"
    if tcfg.get("pointer_min_frac") is not None:
        cmd += f" --pointer-min-frac {tcfg['pointer_min_frac']:g}"
    if tcfg.get("head", {}).get("global_last") is False and tcfg.get("backbone", {}).get("pointer", True):
        cmd += " --no-global-pointer"
    if tcfg.get("backbone_type", "small") != "small":
        cmd += f" --backbone {tcfg['backbone_type']} --model-path {tcfg.get('model_path')}"
    b = tcfg.get("backbone", {})
    if b.get("stem") == "conv" and b.get("pointer") is False:
        cmd += " --legacy-backbone"
    if tcfg.get("init_from"):
        cmd += f" --init-from {init_from or tcfg['init_from']}"
    return cmd


def _stage_line(ev: dict) -> str:
    return (f"{ev.get('schedule', 'step cosine')}, {ev['steps']} steps ({ev['epochs']:.2f} epochs over {ev['train_examples']} "
            f"balanced examples from {ev['train_frames']} start frames), {ev['train_seconds'] / 60:.1f} min, "
            f"**{ev['examples_per_s']:.1f} examples/s** in its last run segment"
            + (" — ended by the time budget." if ev["stopped_by_time"] else "."))


def _load_compare(spec: str, ev: dict, tcfg: dict) -> tuple[str, dict, str, bool]:
    """A ``--compare DIR[=label]`` entry: (label, its eval.json, its training time in words, earlier stages included,
    whether it has gain tokens)."""
    d, _, label = spec.partition("=")
    dp = Path(d)
    for f in ("eval.json", "train_config.json"):
        if not (dp / f).is_file():
            raise ValueError(f"--compare {spec}: {dp / f} not found (a folder written by lime-sim train)")
    oev = json.loads((dp / "eval.json").read_text())
    otc = json.loads((dp / "train_config.json").read_text())
    if "trained" not in oev.get("evals", {}):
        raise ValueError(f"--compare {spec}: {dp / 'eval.json'} has no final validation (trained without it?)")
    n_o, n_s = oev["evals"]["trained"]["seen"]["all"]["n"], ev["evals"].get("trained", {}).get("seen", {}).get("all", {}).get("n")
    if Path(otc.get("val_data") or "").resolve() != Path(tcfg.get("val_data") or "").resolve() or n_o != n_s:
        raise ValueError(f"--compare {spec}: validated on {otc.get('val_data')} ({n_o} examples), this checkpoint on "
                         f"{tcfg.get('val_data')} ({n_s}); the rows would not be comparable")
    minutes = f"{oev['train_seconds'] / 60:.0f} min of training"
    if otc.get("init_from"):  # a warm start: name the earlier stage's time when its folder still says it
        prev = Path(otc["init_from"])
        if (prev / "eval.json").is_file():
            minutes = f"{(oev['train_seconds'] + json.loads((prev / 'eval.json').read_text())['train_seconds']) / 60:.0f} min of training"
        else:
            minutes += ", plus that of the checkpoint it was warm-started from"
    return (label or dp.name), oev, minutes, otc.get("model", {}).get("use_gain", True)


def write_report(ckpt: str, data: str, val_data: str | None = None, timings: str | None = None, out: str | None = None,
                 previous: list[str] | None = None, compare: list[str] | None = None, probe: str | None = None,
                 recipe: str | None = None) -> str:
    """``previous``: folders of the earlier stages when ``ckpt`` was warm-started (``--init-from``), oldest first.

    ``compare``: other training folders (``DIR`` or ``DIR=label``) whose final validation numbers get a row of the
    validation table; they must have been validated on the same dataset with the same number of examples."""
    ck = Path(ckpt)
    prev = [(Path(d), json.loads((Path(d) / "eval.json").read_text()), json.loads((Path(d) / "train_config.json").read_text()))
            for d in (previous or [])]
    ev = json.loads((ck / "eval.json").read_text())
    tcfg = json.loads((ck / "train_config.json").read_text())
    others = [_load_compare(c, ev, tcfg) for c in (compare or [])]
    from lime_sim.train.data import data_folders

    # the first folder of a comma-separated --data is the standard dataset; the others are supplementary
    data, *extra = data_folders(data)
    val_extra: list[str] = []
    if val_data:
        val_data, *val_extra = data_folders(val_data)
    supp = [(f, json.loads((Path(f) / "dataset.json").read_text()), json.loads((Path(f) / "stats.json").read_text()))
            for f in [*extra, *val_extra]]
    dstats = json.loads((Path(data) / "stats.json").read_text())
    dmeta = json.loads((Path(data) / "dataset.json").read_text())
    vstats = json.loads((Path(val_data) / "stats.json").read_text()) if val_data else None
    vmeta = json.loads((Path(val_data) / "dataset.json").read_text()) if val_data else None
    tim = json.loads(Path(timings).read_text()) if timings and os.path.exists(timings) else {}
    out_p = Path(out) if out else ck / "TRAINING_REPORT.md"
    out_p.parent.mkdir(parents=True, exist_ok=True)
    size_mb = (ck / "model.safetensors").stat().st_size / 1e6
    cfg = json.loads((ck / "config.json").read_text())
    import numpy as np

    n_params = int(sum(np.prod(s) for s in cfg["tensors"].values()))
    use_gain = cfg["architecture"].get("model", {}).get("use_gain", True)
    from lime_sim.train.loop import portable_path as _pp

    L = _intro_md(use_gain, out_p, out is None, ev)
    data_pp, val_pp, ckpt_pp = _pp(data), _pp(val_data), _pp(ckpt)
    L += _commands_md(recipe, dmeta, vmeta, supp, prev, tcfg, cfg, data_pp, val_pp, ckpt_pp, extra, val_extra)
    L.append(f"Training config: batch {tcfg['batch_size']}, AdamW lr {tcfg['lr']:g} (β = 0.9, 0.98), weight decay "
             f"{tcfg['weight_decay']}, warm-up ratio {tcfg['warmup_ratio']}, cosine to {tcfg['min_lr_ratio']}×lr, grad clip "
             f"{tcfg['grad_clip']}, λ_pose = 1, hidden-state noise 0.01, one intent per intent kind per pair and epoch, "
             f"seed {tcfg['seed']}. Model: {n_params / 1e6:.2f} M parameters, `model.safetensors` {size_mb:.1f} MB.\n")
    L += _data_md(dmeta, dstats, vmeta, vstats, supp, data_pp)
    L += _training_md(prev, tcfg, ev, ck, out_p)
    L += _validation_md(ev, prev, others, use_gain)
    L += _times_md(tim, prev, ev, dstats)
    L += _notes_md(prev, probe, ck)
    out_p.write_text("\n".join(L) + "\n")
    return str(out_p)


def _intro_md(use_gain: bool, out_p: Path, default_out: bool, ev: dict) -> list[str]:
    """The title and the paragraph saying what the checkpoint is and where it was measured."""
    from lime_sim.train.loop import portable_path as _pp

    shipped_default = out_p.resolve().parent == (Path(__file__).resolve().parents[1] / "checkpoints" / "lime-small")
    where = _pp(str(out_p.parent))
    L: list[str] = []
    if use_gain:
        L.append("# LIME-small: training report\n")
        intro = ("The default checkpoint of the `lime` policy (`lime_sim/checkpoints/lime-small/`), trained by this project's "
                 if shipped_default or default_out else
                 f"A LIME-small checkpoint (`{where}/`, use it with `--policies lime@{where}`), "
                 "trained by this project's ")
    else:
        L.append("# LIME-small w/o gain: training report\n")
        intro = ("The paper's 'w/o gain' ablation (no observation-gain tokens, no gain loss: the pose head is conditioned "
                 "on the image and intent alone; `lime-sim evaluate --ablations` uses it from "
                 "`lime_sim/checkpoints/lime-small-nogain/`), trained by this project's ")
    L.append(intro + "data engine on pairs mined in generated apartments. All numbers below were measured on this machine "
             f"(2 shared CPU cores, device `{ev['device']}`, {ev['threads']} torch threads) and written by "
             "`lime-sim train-report`.\n")
    return L


def _mine_line(m: dict, folder, shown: set[str]) -> str | None:
    """The ``lime-sim mine`` command of a dataset (None when ``folder`` was shown already: a weighted mix)."""
    from lime_sim.train.loop import portable_path as _pp

    if str(folder) in shown:
        return None
    shown.add(str(folder))
    c_ = m["config"]
    kinds = (c_.get("balance") or {}).get("kinds")
    if m.get("rollouts"):  # navigation rollouts mined into pairs (DAgger)
        return (f"lime-sim mine --rollouts {','.join(str(_pp(r)) for r in m['rollouts'])} --pairs-per-state "
                f"{m.get('pairs_per_state', 2)} --seed {c_['seed']}" + (f" --kinds {','.join(kinds)}" if kinds else "")
                + (f" --rollout-gap {m['gap'][0]}:{m['gap'][1]}" if list(m.get("gap", [2, 5])) != [2, 5] else "")
                + f" --workers {c_['workers']} --out {_pp(folder)}   # rollouts: lime-sim navigate --split train")
    acts = (c_["trajectories"].get("activities") or ())
    return (f"lime-sim mine --split {c_['split']} --offset {c_['offset']} --scenes {c_['scenes']} --tours "
            f"{c_['trajectories']['tours']} --interactions {c_['trajectories']['interactions']}"
            + (f" --activities {','.join(acts)}" if acts else "") + f" --seed {c_['seed']}"
            + (f" --kinds {','.join(kinds)}" if kinds else "")
            + (f" --preset {c_['preset']}" if c_.get("preset", "apartment") != "apartment" else "")
            + f" --workers {c_['workers']} --out {_pp(folder)}")


def _commands_md(recipe: str | None, dmeta: dict, vmeta: dict | None, supp: list, prev: list, tcfg: dict, cfg: dict,
                 data, val_data, ckpt, extra: list[str], val_extra: list[str]) -> list[str]:
    """The commands that made the checkpoint (``data``, ``val_data``, ``ckpt``: as provenance records them)."""
    from lime_sim.train.loop import portable_path as _pp

    L = ["## Commands\n"]
    L.append("```bash\n" + (f"lime-sim train recipe {_pp(recipe)}   # = the commands below, then this report\n" if recipe else
                            "# the commands that made this checkpoint (with its recipe file: lime-sim train recipe FILE)\n"))
    shown: set[str] = set()  # a dataset read twice (a weighted mix) was mined once

    def mine(m: dict, folder) -> None:
        line = _mine_line(m, folder, shown)
        if line is not None:
            L.append(line)

    mine(dmeta, data)  # every option the dataset was mined with (offset, activities, kinds, seed, preset)
    if vmeta:
        mine(vmeta, val_data)
    for f, m, _ in supp:  # supplementary datasets
        mine(m, f)
    for i, (_, _, ptc) in enumerate(prev):  # each stage warm-starts from the one before it
        L.append(_train_cmd(ptc, init_from=_pp(prev[i - 1][0]) if i else None))
    L.append(_train_cmd(tcfg, init_from=_pp(prev[-1][0]) if prev else None))
    for ch in (cfg.get("provenance") or {}).get("sampling_changes") or ():
        L.append(f"lime-sim policy sampling {ckpt} --noise-scale {ch['noise_scale'][1]:g} --why '…'   # {ch['why']}")
    all_data = ",".join(str(_pp(f)) for f in [data, *extra])
    all_val = ",".join(str(_pp(f)) for f in [val_data, *val_extra]) if val_data else None
    L.append(f"lime-sim train-report {ckpt} --data {all_data} --val-data {all_val}"
             + "".join(f" --previous {d}" for d, _, _ in prev) + "\n```\n")
    return L


def _data_md(dmeta: dict, dstats: dict, vmeta: dict | None, vstats: dict | None, supp: list, data) -> list[str]:
    """The Data section: scenes, frames, filter, the train / val statistics, supplementary datasets, balance."""
    from lime_sim.train.loop import portable_path as _pp

    mc = dmeta["config"]
    L = ["## Data\n"]
    a = L.append
    sd = dmeta["seeds"]
    a(f"* training scenes: `apartment` preset, split `train`, seeds {sd[0]}–{sd[1]} ({dstats['scenes']} scenes)")
    if vmeta and vstats is not None:
        a(f"* validation scenes: split `val`, seeds {vmeta['seeds'][0]}–{vmeta['seeds'][1]} ({vstats['scenes']} scenes); "
          "the `bench` split (9000–9999) was not touched")
    a(f"* frames {mc['trajectories']['width']}×{mc['trajectories']['height']} px (16:9 like the benchmark camera), "
      f"f ~ U(260, 350)·W/640; {mc['trajectories']['tours']} room tour + {mc['trajectories']['interactions']} "
      "interaction clips per scene; displacement filter "
      f"{mc['filter']['min_translation']}–{mc['filter']['max_translation']} m or "
      f"{mc['filter']['min_rotation_deg']}–{mc['filter']['max_rotation_deg']}°; privileged labeller\n")
    a("| | train | val |\n|---|---|---|")
    for k in ("pairs", "info_gain_pairs", "intentions", "heldout_intentions", "examples_mined", "examples_balanced", "quota"):
        a(f"| {k} | {dstats.get(k)} | {vstats.get(k) if vstats else '–'} |")
    a(f"| pairs by source | {dstats['by_source_pairs']} | {vstats['by_source_pairs'] if vstats else '–'} |")
    a(f"| pairs by activity | {dstats['by_activity_pairs']} | {vstats['by_activity_pairs'] if vstats else '–'} |")
    a(f"| translation (m) mean / p50 / p90 / max | {' / '.join(_f(dstats['translation_m'][k], 2) for k in ('mean', 'p50', 'p90', 'max'))} | "
      + (" / ".join(_f(vstats['translation_m'][k], 2) for k in ("mean", "p50", "p90", "max")) if vstats else "–") + " |")
    a(f"| rotation (°) mean / p50 / p90 / max | {' / '.join(_f(dstats['rotation_deg'][k], 1) for k in ('mean', 'p50', 'p90', 'max'))} | "
      + (" / ".join(_f(vstats['rotation_deg'][k], 1) for k in ("mean", "p50", "p90", "max")) if vstats else "–") + " |")
    listed = [str(data)]
    for f, m, st_ in supp:
        n_read = sum(1 for g, _, _ in supp if str(g) == str(f)) + (str(f) == str(data))
        if str(f) in listed:
            continue
        listed.append(str(f))
        a(f"\nSupplementary dataset `{_pp(f)}` (split `{m['split']}`, seeds {m['seeds'][0]}–{m['seeds'][1]}): "
          f"{st_.get('pairs')} pairs, {st_.get('examples_balanced')} balanced examples; pairs by activity "
          f"{st_['by_activity_pairs']}" + (f"; read {n_read} times (its examples weigh {n_read}×)" if n_read > 1 else "")
          + ".")
    a("\nBalanced training examples per factor (mined → kept):\n")
    for f_, d in dstats["balanced"].items():
        a(f"* **{f_}**: " + ", ".join(f"{k} {dstats['mined'][f_].get(k, 0)}→{v}" for k, v in d.items()))
    a("\n![dataset balance](dataset_balance.png)\n")
    return L


def _training_md(prev: list, tcfg: dict, ev: dict, ck: Path, out_p: Path) -> list[str]:
    """The Training section: each stage's schedule and curves (copied next to the report), sampled losses."""
    L = ["## Training\n"]
    a = L.append
    if prev:
        for i, (d, pev, ptc) in enumerate(prev, 1):
            a(f"Stage {i} (`{ptc['out']}`): {_stage_line(pev)}\n")
            if (d / "curves.png").is_file():
                import shutil

                shutil.copyfile(d / "curves.png", out_p.parent / f"curves_stage{i}.png")
                a(f"![stage {i} loss curves](curves_stage{i}.png)\n")
        a(f"Stage {len(prev) + 1} (`{tcfg['out']}`, warm start from stage {len(prev)}"
          + (", pose loss into the backbone" if tcfg.get("model", {}).get("pose_grad") else "") + f"): {_stage_line(ev)}\n")
    else:
        a(f"Schedule: {_stage_line(ev)}\n")
    a("![loss curves](curves.png)\n")
    hist = [json.loads(x) for x in (ck / "metrics.jsonl").read_text().splitlines() if x.strip()]
    vals = [h for h in hist if "val_gain" in h]
    if vals:
        a("| step | train gain CE | train pose loss | val gain CE | val pose loss |\n|---|---|---|---|---|")
        rows = vals[:: max(1, len(vals) // 8)]
        for h in rows + ([vals[-1]] if rows[-1] is not vals[-1] else []):
            a(f"| {h['step']} | {h['gain']:.3f} | {h['pose']:.3f} | {h['val_gain']:.3f} | {h['val_pose']:.3f} |")
        a("")
    return L


def _validation_md(ev: dict, prev: list, others: list, use_gain: bool) -> list[str]:
    """The validation section: the model table (baselines, stages, compared folders) and the per-kind tables."""
    L = ["## Validation on held-out scenes\n"]
    a = L.append
    evs = ev["evals"]
    tr, un = evs.get("trained", {}), evs.get("untrained", {})
    if prev:  # the untrained model is the first stage's; each earlier stage's final numbers get a row
        un = prev[0][1]["evals"].get("untrained", {})
    if not tr:
        return L

    def G(v):  # gain figures mean nothing for a model without gain tokens
        return v if use_gain else None

    s_all, h_all = tr["seen"]["all"], tr["heldout"]["all"]
    u_all = un.get("seen", {}).get("all", {})
    a(f"{s_all['n']} validation examples (pair × intent kind, seen phrasing; {h_all.get('n', 0)} of them also with a "
      "held-out phrasing). Errors are translation (m) / rotation (°) against the mined goal pose; mean-of-5 = chordal "
      "mean of 5 samples; best-of-5 = the sample with the smallest motion-cost error.\n")
    a("| model | mean-of-5 t (m) | mean-of-5 r (°) | best-of-5 t (m) | best-of-5 r (°) | gain CE |\n|---|---|---|---|---|---|")
    a(f"| dataset mean motion | {_f(s_all['base_t'])} | {_f(s_all['base_r'], 1)} | – | – | – |")
    if u_all:
        a(f"| untrained model | {_f(u_all['mean_t'])} | {_f(u_all['mean_r'], 1)} | {_f(u_all['best_t'])} | "
          f"{_f(u_all['best_r'], 1)} | {_f(G(un['teacher_forced']['gain']))} |")
    for i, (_, pev, _) in enumerate(prev, 1):
        pt = pev["evals"].get("trained", {})
        if pt:
            p_all = pt["seen"]["all"]
            a(f"| after stage {i} (seen phrasings) | {_f(p_all['mean_t'])} | {_f(p_all['mean_r'], 1)} | {_f(p_all['best_t'])} | "
              f"{_f(p_all['best_r'], 1)} | {_f(pt['teacher_forced']['gain'])} |")
    a(f"| **LIME-small, trained (seen phrasings)** | **{_f(s_all['mean_t'])}** | **{_f(s_all['mean_r'], 1)}** | {_f(s_all['best_t'])} | "
      f"{_f(s_all['best_r'], 1)} | {_f(G(tr['teacher_forced']['gain']))} |")
    for label, oev, minutes, o_gain in others:
        o_all, ot = oev["evals"]["trained"]["seen"]["all"], oev["evals"]["trained"]
        a(f"| {label} ({minutes}; seen phrasings) | {_f(o_all['mean_t'])} | {_f(o_all['mean_r'], 1)} | "
          f"{_f(o_all['best_t'])} | {_f(o_all['best_r'], 1)} | "
          f"{_f(ot['teacher_forced'].get('gain') if o_gain else None)} |")
    if h_all:
        a(f"| LIME-small (held-out phrasings) | {_f(h_all['mean_t'])} | {_f(h_all['mean_r'], 1)} | {_f(h_all['best_t'])} | "
          f"{_f(h_all['best_r'], 1)} | – |")
    return L + _by_kind_md(tr, use_gain)


def _by_kind_md(tr: dict, use_gain: bool) -> list[str]:
    """Per intent kind (seen phrasings), seen vs held-out phrasings, sample generations."""
    L: list[str] = []
    a = L.append

    def G(v):  # gain figures mean nothing for a model without gain tokens
        return v if use_gain else None

    s_all, h_all = tr["seen"]["all"], tr["heldout"]["all"]
    a("\nPer intent kind (seen phrasings): errors, sample spread (mean distance of the 5 sample positions to their "
      "mean; mean angle of the 5 rotations to their chordal mean) and the rate at which the generated gain names "
      "the intent's target object (category or synonym; the ground-truth caption's rate for reference).\n")
    a("| kind | n | mean-of-5 t / r | baseline t / r | spread t (m) | spread r (°) | gain names target | GT caption names target |")
    a("|---|---|---|---|---|---|---|---|")
    for k, d in tr["seen"]["by_kind"].items():
        a(f"| {k} | {d['n']} | {_f(d['mean_t'])} / {_f(d['mean_r'], 1)} | {_f(d['base_t'])} / {_f(d['base_r'], 1)} | "
          f"{_f(d['spread_t'])} | {_f(d['spread_r'], 1)} | {_pct(G(d['target_named_rate']))} | {_pct(d['gt_caption_target_rate'])} |")
    a(f"| all | {s_all['n']} | {_f(s_all['mean_t'])} / {_f(s_all['mean_r'], 1)} | {_f(s_all['base_t'])} / {_f(s_all['base_r'], 1)} | "
      f"{_f(s_all['spread_t'])} | {_f(s_all['spread_r'], 1)} | {_pct(G(s_all['target_named_rate']))} | {_pct(s_all['gt_caption_target_rate'])} |")
    if h_all:
        a("\nSeen vs held-out phrasings (same pairs and kinds; held-out templates: "
          "`lime_sim.language.intents.HELDOUT_TEMPLATES`, never trained on; words they add are `<unk>` to the model):\n")
        a("| phrasing | n | mean-of-5 t | mean-of-5 r | best-of-5 t | best-of-5 r | gain names target |\n|---|---|---|---|---|---|---|")
        for name, d in (("seen", s_all), ("held-out", h_all)):
            a(f"| {name} | {d['n']} | {_f(d['mean_t'])} | {_f(d['mean_r'], 1)} | {_f(d['best_t'])} | {_f(d['best_r'], 1)} | "
              f"{_pct(G(d['target_named_rate']))} |")
        a("\nBy kind, held-out phrasings: " + "; ".join(
            f"{k} t {_f(d['mean_t'])} m / r {_f(d['mean_r'], 1)}° / names target {_pct(G(d['target_named_rate']))}"
            for k, d in tr["heldout"]["by_kind"].items()))
    if use_gain:
        a("\nSample generations (validation, seen phrasings):\n")
    for e in (tr["seen"]["examples"][:8] if use_gain else []):
        a(f"* [{e['kind']}] *{e['intent']}* → “{e['gain']}” (mean-of-5 error {e['mean_t']:.2f} m, {e['mean_r']:.0f}°)")
    return L


def _times_md(tim: dict, prev: list, ev: dict, dstats: dict) -> list[str]:
    """Time per stage on this machine and the mining throughput."""
    evs = ev["evals"]
    L = ["\n## Time per stage (this machine)\n", "| stage | minutes |\n|---|---|"]
    a = L.append
    for k, v in tim.items():
        a(f"| {k} | {v / 60:.1f} |")
    for i, (_, pev, _) in enumerate(prev, 1):
        a(f"| training loop, stage {i} | {pev['train_seconds'] / 60:.1f} |")
    a(f"| training loop{f', stage {len(prev) + 1}' if prev else ''} (inside `train`) | {ev['train_seconds'] / 60:.1f} |")
    for tag in ("untrained", "initial", "trained"):
        if tag in evs and "seconds" in evs[tag]:
            a(f"| validation sampling ({tag}) | {evs[tag]['seconds'] / 60:.1f} |")
    a(f"\nMining throughput (train): {_f(dstats.get('mining', {}).get('pairs_per_s'), 1)} pairs/s "
      f"({dstats.get('mining', {}).get('new_pairs')} pairs in {_f(dstats.get('mining', {}).get('seconds', 0) / 60, 1)} min).\n")
    return L


def _notes_md(prev: list, probe: str | None, ck: Path) -> list[str]:
    """Each earlier stage's REPORT_NOTES.md, the grounding-probe table, and the checkpoint's own notes."""
    L: list[str] = []
    a = L.append
    for i, (d, _, _) in enumerate(prev, 1):
        if (d / "REPORT_NOTES.md").is_file():
            a(f"\n## Notes on stage {i}\n\n" + (d / "REPORT_NOTES.md").read_text())
    probe_p = Path(probe) if probe else ck / "probe.json"
    if probe_p.is_file():
        pr = json.loads(probe_p.read_text())
        a("\n## Grounding probes (`lime-sim policy probe`)\n")
        a(f"{pr.get('starts', '?') if not isinstance(pr.get('starts'), list) else len(pr['starts'])} starts from "
          f"val-split scenes with the named target in view (never the benchmark's scenes). Does the policy look where "
          "it is told? Bearing→yaw correlation, median direction error of the first step, how often the first step gets "
          "closer, the mirror test (lateral motion on the mirrored image; negative = grounded), name-swap vs flow-noise "
          "sensitivity, and whether the generated gain names the target and the right side.\n")
        a(pr["table"])
    notes = ck / "REPORT_NOTES.md"
    if notes.is_file():
        a("\n" + notes.read_text())
    return L
