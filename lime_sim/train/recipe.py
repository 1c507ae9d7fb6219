"""Training recipes as data: a YAML file of stages (``lime-sim`` commands) that one command runs.

A recipe names its stages in order; each stage is one ``lime-sim`` command line (``mine``, ``navigate``,
``train``, ``policy sampling``, ``policy probe``, ``train-report``, ...) with placeholders filled from the run:

* ``{workdir}`` — the folder every dataset, rollout and checkpoint of the recipe lives in (``--workdir``);
* ``{workers}``, ``{threads}`` — process-pool workers and torch threads (``--workers``, ``--threads``);
* ``{recipe}`` — the recipe file itself (so a report can name the command that made it).

A stage is **complete** when its ``done`` path (relative to the workdir) exists, and is then skipped; a stage
without ``done`` is idempotent and always runs (e.g. setting a checkpoint's sampling temperature). A stage
interrupted half way resumes: when its ``resume_if`` path exists but ``done`` does not, its ``resume`` command
runs instead of ``run`` (``navigate --resume DIR``), or ``run`` with ``resume_args`` appended (``--resume`` of
``train``); mining resumes by itself (it skips
finished shards). Each stage's wall-clock seconds are added to ``{workdir}/timings.json``, which the recipe's
``train-report`` stage turns into the report's "time per stage" table.

Format (``format: lime_sim.recipe/1``)::

    format: lime_sim.recipe/1
    name: tiny
    description: one line
    final: ckpt/tiny            # the checkpoint the recipe produces (relative to the workdir)
    stages:
      - name: mine-train
        minutes: 0.5            # expected minutes on the reference machine (printed by --dry-run)
        run: mine --split train --scenes 2 --out {workdir}/data/train
        done: data/train/stats.json
"""

from __future__ import annotations

import json
import re
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

FORMAT = "lime_sim.recipe/1"
_PLACEHOLDER = re.compile(r"\{(\w+)\}")
_NAME = re.compile(r"^[a-z0-9][a-z0-9_.-]{0,63}$")
#: files of a checkpoint folder that ``--ship`` copies (the ones that exist)
SHIP_FILES = ("config.json", "model.safetensors", "curves.png", "curves_stage1.png", "dataset_balance.png",
              "probe.json", "TRAINING_REPORT.md")


class RecipeError(ValueError):
    """A recipe file that cannot be read or run; the message names the file and the key."""


class Stage(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str
    run: str = Field(min_length=1, max_length=4000)
    minutes: float = Field(default=0.0, ge=0.0, le=10_000.0)
    done: str | None = None
    resume_if: str | None = None
    resume: str | None = None
    resume_args: str | None = None
    note: str | None = None

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not _NAME.match(v):
            raise ValueError(f"stage name {v!r} must be lower-case letters, digits, '-', '_' or '.' (≤ 64)")
        return v

    @field_validator("done", "resume_if")
    @classmethod
    def _relative(cls, v: str | None) -> str | None:
        if v is not None and (Path(v).is_absolute() or ".." in Path(v).parts):
            raise ValueError(f"{v!r} must be a path inside the workdir (relative, no '..')")
        return v

    @model_validator(mode="after")
    def _resume_pair(self) -> Stage:
        has = (self.resume is not None) + (self.resume_args is not None)
        if has > 1:
            raise ValueError("give resume (a whole command) or resume_args (appended to run), not both")
        if bool(has) != (self.resume_if is not None):
            raise ValueError("resume_if goes with resume or resume_args")
        return self


class Recipe(BaseModel):
    model_config = ConfigDict(extra="forbid")

    format: str
    name: str
    description: str = ""
    final: str
    stages: list[Stage] = Field(min_length=1, max_length=500)

    @field_validator("format")
    @classmethod
    def _format(cls, v: str) -> str:
        if v != FORMAT:
            raise ValueError(f"format must be {FORMAT!r}, got {v!r}")
        return v

    @model_validator(mode="after")
    def _unique(self) -> Recipe:
        seen: set[str] = set()
        for s in self.stages:
            if s.name in seen:
                raise ValueError(f"stage name {s.name!r} appears twice")
            seen.add(s.name)
        return self

    @property
    def minutes(self) -> float:
        return float(sum(s.minutes for s in self.stages))


def load_recipe(path: str | Path) -> Recipe:
    """Read and validate a recipe file; ``RecipeError`` names the file and the offending key."""
    from lime_sim.world.spec import SceneError, safe_load_yaml

    p = Path(path)
    if not p.is_file():
        raise RecipeError(f"{p}: no such recipe file (or not a regular file)")
    if p.stat().st_size > 1_000_000:
        raise RecipeError(f"{p}: larger than 1 MB; a recipe is a short YAML file")
    try:
        raw = safe_load_yaml(p.read_text(encoding="utf-8"), str(p))
    except UnicodeDecodeError:
        raise RecipeError(f"{p}: not UTF-8 text") from None
    except SceneError as e:
        raise RecipeError(str(e)) from None
    if not isinstance(raw, dict):
        raise RecipeError(f"{p}: a recipe is a mapping with format, name, final and stages")
    try:
        return Recipe.model_validate(raw)
    except ValidationError as e:
        err = e.errors()[0]
        where = ".".join(str(x) for x in err["loc"])
        raise RecipeError(f"{p}: {where}: {err['msg']}") from None


def _fill(text: str, values: dict[str, str], where: str) -> str:
    def sub(m: re.Match) -> str:
        k = m.group(1)
        if k not in values:
            raise RecipeError(f"{where}: unknown placeholder {{{k}}} (known: {', '.join(sorted(values))})")
        return values[k]

    return _PLACEHOLDER.sub(sub, text)


def stage_argv(stage: Stage, values: dict[str, str], workdir: Path) -> tuple[list[str], str]:
    """The ``lime-sim`` arguments a stage runs now (its resume command when it was interrupted) and which."""
    which = "run"
    cmd = stage.run
    if stage.resume_if is not None and (workdir / stage.resume_if).exists():
        which = "resume"
        cmd = stage.resume if stage.resume is not None else f"{stage.run} {stage.resume_args}"
    filled = _fill(cmd, values, f"stage {stage.name}")
    try:
        argv = shlex.split(filled)
    except ValueError as e:
        raise RecipeError(f"stage {stage.name}: {e}") from None
    if argv and argv[0] == "lime-sim":
        argv = argv[1:]
    if not argv:
        raise RecipeError(f"stage {stage.name}: empty command")
    return argv, which


def is_done(stage: Stage, workdir: Path) -> bool:
    return stage.done is not None and (workdir / stage.done).exists()


def _add_timing(workdir: Path, name: str, seconds: float) -> None:
    p = workdir / "timings.json"
    d = json.loads(p.read_text()) if p.is_file() else {}
    d[name] = float(d.get(name, 0.0)) + float(seconds)
    tmp = p.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(d, indent=1))
    tmp.replace(p)


def plan(recipe: Recipe, recipe_path: str | Path, workdir: str | Path, workers: int = 2, threads: int = 2) -> list[dict]:
    """Every stage with the command it would run now, whether it is complete, and its expected minutes."""
    wd = Path(workdir)
    values = {"workdir": str(wd), "workers": str(workers), "threads": str(threads), "recipe": str(recipe_path)}
    rows = []
    for s in recipe.stages:
        argv, which = stage_argv(s, values, wd)
        rows.append({"name": s.name, "argv": argv, "which": which, "done": is_done(s, wd), "minutes": s.minutes})
    return rows


def format_plan(recipe: Recipe, rows: list[dict]) -> str:
    lines = [f"recipe {recipe.name}: {len(rows)} stages, about {recipe.minutes:.0f} min on the reference machine "
             f"(2 CPU cores); {sum(r['done'] for r in rows)} complete"]
    for i, r in enumerate(rows, 1):
        state = "done" if r["done"] else ("resume" if r["which"] == "resume" else "todo")
        lines.append(f"[{i:>2}/{len(rows)}] {r['name']} ({r['minutes']:.1f} min, {state})")
        lines.append("    lime-sim " + shlex.join(r["argv"]))
    return "\n".join(lines)


def run_recipe(recipe: Recipe, recipe_path: str | Path, workdir: str | Path, workers: int = 2, threads: int = 2,
               ship: str | Path | None = None, log: Callable[[str], Any] = print,
               runner: Callable[[list[str]], int] | None = None) -> dict:
    """Run every stage not yet complete, in order; stop at the first that fails (``RecipeError``).

    ``runner`` runs one ``lime-sim`` argument list and returns its exit status (default: a subprocess of this
    interpreter, so the recipe uses the same installation). Returns ``{"stages": [...], "final": path}``.
    """
    wd = Path(workdir)
    wd.mkdir(parents=True, exist_ok=True)
    run_one = runner or _subprocess_runner
    values = {"workdir": str(wd), "workers": str(workers), "threads": str(threads), "recipe": str(recipe_path)}
    done_rows = []
    t_all = time.perf_counter()
    for i, s in enumerate(recipe.stages, 1):
        head = f"[{i}/{len(recipe.stages)}] {s.name}"
        if is_done(s, wd):
            log(f"{head}: complete ({s.done}), skipped")
            done_rows.append({"name": s.name, "skipped": True, "seconds": 0.0})
            continue
        argv, which = stage_argv(s, values, wd)
        log(f"{head}: {'resuming' if which == 'resume' else 'running'} (about {s.minutes:.1f} min)\n    lime-sim "
            + shlex.join(argv))
        t0 = time.perf_counter()
        rc = run_one(argv)
        secs = time.perf_counter() - t0
        _add_timing(wd, s.name, secs)
        if rc != 0:
            raise RecipeError(f"stage {s.name} failed with exit status {rc}; fix the cause and run the recipe again: "
                              "complete stages are skipped and this one resumes")
        if s.done is not None and not (wd / s.done).exists():
            raise RecipeError(f"stage {s.name} exited 0 but did not write {s.done}")
        log(f"{head}: done in {secs / 60:.1f} min")
        done_rows.append({"name": s.name, "skipped": False, "seconds": secs})
    final = wd / recipe.final
    if not (final / "config.json").is_file():
        raise RecipeError(f"the recipe's final checkpoint {final} has no config.json")
    if ship is not None:
        dst = Path(ship)
        dst.mkdir(parents=True, exist_ok=True)
        for f in SHIP_FILES:
            if (final / f).is_file():
                shutil.copy2(final / f, dst / f)
        log(f"shipped {final} to {dst}")
    log(f"recipe {recipe.name}: {sum(not r['skipped'] for r in done_rows)} stages run, "
        f"{(time.perf_counter() - t_all) / 60:.1f} min; checkpoint {final}")
    return {"stages": done_rows, "final": str(final)}


def _subprocess_runner(argv: list[str]) -> int:
    sys.stdout.flush()
    return subprocess.call([sys.executable, "-m", "lime_sim.cli.main", *argv], stdout=sys.stdout)
