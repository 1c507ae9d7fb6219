"""``lime-sim mine`` and ``lime-sim data stats|show|balance``: mine start–goal pairs and look at a dataset."""

from __future__ import annotations

import json

import typer

from lime_sim.cli.options import backend_option, fail

app = typer.Typer(help="Mined datasets: statistics, one labelled pair side by side, re-balancing.", no_args_is_help=True)


#: MineConfig fields → the ``mine`` options that set them (for its error messages)
MINE_OPTIONS = {"scenes_per_shard": "--scenes-per-shard", "scenes": "--scenes", "workers": "--workers",
                "offset": "--offset", "width": "--width", "height": "--height",
                "tours and interactions": "--tours and --interactions", "max_translation": "--max-translation",
                "max_rotation": "--max-rotation", "keep_fraction": "--keep-fraction"}


def _as_options(message: str) -> str:
    """A MineConfig problem with its field names given as the options that set them."""
    import re

    pattern = "|".join(re.escape(k) for k in sorted(MINE_OPTIONS, key=len, reverse=True))
    return re.sub(rf"(?<![\w-])({pattern})(?= must)", lambda m: MINE_OPTIONS[m.group(1)], message)


def _check_not_empty(stats: dict, out: str) -> None:
    """A mining run that ends with no pair is an error (exit 1): there is nothing to train on."""
    if not stats.get("pairs"):
        fail(f"no pairs were mined into {out}: the dataset is empty (check the scenes, the frame size and the "
             f"displacement filter)", code=1)


def mine_cmd(
    out: str = typer.Option(..., "--out", help="Dataset folder (created; an existing one is resumed)."),
    scenes: int = typer.Option(200, "--scenes", help="Number of generated scenes (seeds from the split)."),
    split: str = typer.Option("train", help="Scene-seed split: train or val (bench/test are reserved)."),
    offset: int = typer.Option(0, help="Skip this many seeds of the split."),
    workers: int = typer.Option(1, help="Worker processes (each has its own renderer)."),
    scenes_per_shard: int = typer.Option(4, help="Scenes per shard (the unit of resume)."),
    labeller: str = typer.Option("privileged", help="privileged or vlm."),
    vlm_url: str = typer.Option(None, help="VLM labeller: OpenAI-compatible base URL."),
    vlm_model: str = typer.Option(None, help="VLM labeller: model name."),
    external: str = typer.Option(None, help="Mine an external egocentric folder (rgb/, poses, intrinsics.json) instead."),
    rollouts: str = typer.Option(None, help="Mine rollouts instead (DAgger): comma-separated `lime-sim navigate "
                                            "--split train` outputs or `lime-sim evaluate` runs on a train-split "
                                            "benchmark (`evaluate generate --split train`); every visited camera pose "
                                            "starts pairs of its family's expert: the shortest way to the target "
                                            "(navigation, target-approaching: \"go to\"; exploration: \"find\"), the "
                                            "example's goal view (perspective-shift). Train split only."),
    pairs_per_state: int = typer.Option(2, min=1, help="--rollouts: pairs per visited state."),
    states_per_episode: int = typer.Option(0, min=0, help="--rollouts: at most this many visited states per episode "
                                           "(its start and others drawn evenly from the rest; 0: all)."),
    rollout_states: str = typer.Option("all", help="--rollouts: which visited states start pairs: all, or "
                                       "false_sightings (those whose view the pointer called \"in view\" — not-in-view "
                                       "below the own stop's 0.2 — while the judge saw none of the target: the "
                                       "pointer's hard negatives; needs rollouts that recorded looks, `navigate --stop "
                                       "look` or own)."),
    rollout_gap: str = typer.Option("2:5", help="--rollouts: MIN:MAX, the frames along the way (0.35 m each) a pair "
                                    "ends at (the arrival when nearer)."),
    tours: int = typer.Option(1, help="Room tours per scene."),
    interactions: int = typer.Option(6, help="Interaction clips per scene."),
    activities: str = typer.Option(None, help="Comma-separated interaction activities to cycle through (default: the "
                                   "standard cycle; e.g. look_down,walk_behind,approach for a supplementary dataset). "
                                   "Known: approach, look_under, walk_around, look_up, turn_to, step_back, look_down, "
                                   "walk_behind, look_around, walk_to, search_to (walk_to asking \"find <it>\"), walk_past (walk_to "
                                   "from in front of a look-alike: the pointer's hard negatives)."),
    max_translation: float = typer.Option(5.0, help="Displacement filter: max translation (m)."),
    max_rotation: float = typer.Option(150.0, help="Displacement filter: max rotation (degrees)."),
    width: int = typer.Option(192, help="Frame width (px); height follows 16:9 unless --height."),
    height: int = typer.Option(108, help="Frame height (px)."),
    seed: int = typer.Option(0, help="Mining seed (trajectories, pair sampling, phrasing)."),
    camera: str = typer.Option("egocentric", help="egocentric (a person's eye height, the paper's video sources) or hand "
                               "(robot-camera-aligned: the hand camera's focal length and the heights its arm reaches — the "
                               "data of the paper's robot-adaptation recipe, `train --init-from CKPT --lora 64`)."),
    keep_fraction: float = typer.Option(0.8, help="Balancing: fraction of examples kept."),
    kinds: str = typer.Option(None, help="Balancing: comma-separated intent kinds to keep (find, inspect, navigate, "
                              "explore; default all). Re-running mine on a finished dataset re-balances it."),
    backend: str = typer.Option("pybullet", help="Simulator backend: pybullet or sapien.", callback=backend_option),
    preset: str = typer.Option("apartment", help="Generator preset of the scenes (lime-sim scenes list); "
                               "apartment-varied: hallways, L-shaped lounges, crowded rooms."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bars."),
) -> None:
    """Mine labelled start–goal pairs from egocentric trajectories in generated scenes into OUT."""
    from lime_sim.data.mining import check_resume, mine, mine_external

    cfg = _mine_config(scenes, split, offset, workers, scenes_per_shard, labeller, vlm_url, vlm_model, tours, interactions,
                       activities, max_translation, max_rotation, width, height, seed, camera, keep_fraction, kinds, backend,
                       preset)
    if rollouts:
        _mine_rollouts(rollouts, out, cfg, split, pairs_per_state, rollout_gap, quiet, states_per_episode, rollout_states)
        return
    if external:  # an external recording is not rendered: the backend plays no part
        stats = mine_external(external, out, cfg)
        _check_not_empty(stats, out)
        typer.echo(json.dumps({k: stats[k] for k in ("pairs", "examples_balanced")}))
        return
    try:
        check_resume(out, cfg)
    except ValueError as e:
        fail(str(e))
    if backend == "sapien":  # say why SAPIEN cannot render here before any worker starts
        _check_sapien()
    stats = mine(out, cfg, progress=not quiet)
    _check_not_empty(stats, out)
    m = stats["this_run"]
    typer.echo(
        f"{stats['pairs']} pairs from {stats['scenes']} scenes ({stats['examples_balanced']} balanced examples) in {out}; "
        f"this run: {m['new_pairs']} pairs in {m['seconds']:.0f} s = {m['pairs_per_s']:.1f} pairs/s"
    )


def _mine_config(scenes: int, split: str, offset: int, workers: int, scenes_per_shard: int, labeller: str,
                 vlm_url: str | None, vlm_model: str | None, tours: int, interactions: int, activities: str | None,
                 max_translation: float, max_rotation: float, width: int, height: int, seed: int, camera: str,
                 keep_fraction: float, kinds: str | None, backend: str, preset: str = "apartment"):
    """``mine``'s options checked (exit 2 on bad ones) and turned into a MineConfig, before the dataset folder exists."""
    import math

    from lime_sim.data.balance import BalanceConfig
    from lime_sim.data.mining import MineConfig
    from lime_sim.data.pose import DisplacementFilter
    from lime_sim.data.trajectories import TrajectoryConfig

    opts = {}
    if vlm_url:
        opts["base_url"] = vlm_url
    if vlm_model:
        opts["model"] = vlm_model
    if camera not in ("egocentric", "hand"):
        fail(f"--camera must be egocentric or hand, got {camera!r}")
    acts = tuple(a.strip() for a in activities.split(",") if a.strip()) if activities is not None else None
    kind_list = tuple(k.strip() for k in kinds.split(",") if k.strip()) if kinds is not None else None
    for opt, check in (("--activities", lambda: TrajectoryConfig(activities=acts)),
                       ("--kinds", lambda: BalanceConfig(kinds=kind_list))):
        try:  # the configs name what is wrong and what is known
            check()
        except ValueError as e:
            fail(f"{opt}: {e}")
    if split in ("bench", "test"):
        fail(f"split {split!r} is reserved for evaluation; mine from train or val")
    from lime_sim.world.generator import PRESETS

    if preset not in PRESETS:
        fail(f"--preset: unknown generator preset {preset!r} (known: {', '.join(PRESETS)})")
    for opt, v in (("--max-translation", max_translation), ("--max-rotation", max_rotation)):
        if not (math.isfinite(v) and v > 0):
            fail(f"{opt} must be a positive finite number, got {v}")
    try:  # every value checked before the dataset folder exists (MineConfig.problems names the field)
        cfg = MineConfig(
            scenes=scenes, split=split, offset=offset, workers=workers, scenes_per_shard=scenes_per_shard,
            labeller=labeller, labeller_options=opts, seed=seed,
            filter=DisplacementFilter(max_translation=max_translation, max_rotation_deg=max_rotation),
            trajectories=TrajectoryConfig.for_camera(camera, width=width, height=height, tours=tours,
                                                     interactions=interactions, activities=acts),
            balance=BalanceConfig(keep_fraction=keep_fraction, kinds=kind_list), backend=backend, preset=preset,
        )
        cfg.seeds()  # the split holds that many seeds after --offset
    except (ValueError, KeyError) as e:
        fail(_as_options(str(e).strip("'\"")))
    return cfg


def _mine_rollouts(rollouts: str, out: str, cfg, split: str, pairs_per_state: int, rollout_gap: str, quiet: bool,
                   states_per_episode: int = 0, rollout_states: str = "all") -> None:
    """``mine --rollouts``: pairs from the visited states of navigation rollouts (train split only)."""
    from lime_sim.data.rollouts import check_gap, mine_rollouts

    if split != "train":
        fail(f"--rollouts mines training data: --split must be train, got {split!r}")
    try:
        lo, _, hi = rollout_gap.partition(":")
        gap = check_gap((int(lo), int(hi)))
    except ValueError as e:
        fail(f"--rollout-gap: expected MIN:MAX frames, e.g. 2:7, got {rollout_gap!r} ({e})")
    try:
        stats = mine_rollouts([p.strip() for p in rollouts.split(",") if p.strip()], out, cfg, pairs_per_state,
                              progress=not quiet, gap=gap, max_states=states_per_episode or None,
                              states=rollout_states)
    except (ValueError, FileNotFoundError) as e:
        fail(str(e))
    _check_not_empty(stats, out)
    typer.echo(f"{stats['pairs']} pairs from {stats['mining']['episodes']} rollout episodes "
               f"({stats['examples_balanced']} balanced examples) in {out}")


def _check_sapien() -> None:
    try:
        from lime_sim.world.sapien_backend import vulkan_status

        reason = vulkan_status()
    except ImportError as e:
        reason = f"sapien is not installed ({e}); scripts/setup.sh installs the [sapien] extra"
    if reason is not None:
        fail(f"the sapien backend cannot render here: {reason}")


@app.command("stats")
def stats_cmd(data: str = typer.Argument(..., help="Dataset folder.")) -> None:
    """Pairs, scenes, examples and their distributions (recomputed from the shards)."""
    from lime_sim.data.mining import finalize

    s = finalize(data)
    typer.echo(f"pairs {s['pairs']}  scenes {s['scenes']}  with gain {s['info_gain_pairs']}  "
               f"examples mined {s['examples_mined']}  balanced {s['examples_balanced']} (quota {s['quota']})")
    typer.echo(f"translation m: {s['translation_m']}\nrotation deg: {s['rotation_deg']}")
    for f, d in s["balanced"].items():
        typer.echo(f"{f:>12}: " + ", ".join(f"{k}={v}" for k, v in d.items()))
    typer.echo(f"plots: {data}/plots/balance.png")


@app.command("show")
def show_cmd(
    data: str = typer.Argument(..., help="Dataset folder."),
    index: int = typer.Option(0, "--index", "-i", help="Pair index (stream order)."),
    out: str = typer.Option(None, help="PNG to write (default DATA/plots/pair-<index>.png)."),
) -> None:
    """Start and goal frames side by side with the label and the pose summary."""
    from lime_sim.data.show import show_pair

    path = show_pair(data, index, out)
    typer.echo(path)


def register(root: typer.Typer) -> None:
    root.command("mine")(mine_cmd)
    root.add_typer(app, name="data")
