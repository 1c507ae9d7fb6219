"""Training recipes as files: validation, skip/resume logic, the shipped recipes' commands, a tiny recipe end to end."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.main import get_command

try:  # typer carries its own copy of click; the command tree raises its exceptions
    from typer._click.exceptions import UsageError
except ImportError:  # pragma: no cover
    from click import UsageError

from lime_sim.train.recipe import RecipeError, is_done, load_recipe, plan, run_recipe

REPO = Path(__file__).resolve().parents[1]
RECIPES = sorted((REPO / "recipes").glob("*.yaml"))


def _write(tmp_path, text: str, name: str = "r.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD = """format: lime_sim.recipe/1
name: fake
final: ck
stages:
  - name: a
    minutes: 1
    run: mine --out {workdir}/a
    done: a/stats.json
  - name: b
    minutes: 2
    run: train --data {workdir}/a --out {workdir}/ck --steps 3
    done: ck/eval.json
    resume_if: ck/train_state/state.json
    resume_args: --resume
  - name: c
    run: policy sampling {workdir}/ck --noise-scale 0.3 --why x
"""


class FakeRunner:
    """Records the argument lists and writes the files a stage is expected to write."""

    def __init__(self, wd: Path, fail_on: str | None = None, write: bool = True):
        self.wd, self.fail_on, self.write, self.calls = wd, fail_on, write, []

    def __call__(self, argv: list[str]) -> int:
        self.calls.append(argv)
        if self.fail_on and argv[0] == self.fail_on:
            return 3
        if self.write and argv[0] == "mine":
            (self.wd / "a").mkdir(parents=True, exist_ok=True)
            (self.wd / "a" / "stats.json").write_text("{}")
        if self.write and argv[0] == "train":
            (self.wd / "ck").mkdir(parents=True, exist_ok=True)
            (self.wd / "ck" / "eval.json").write_text("{}")
            (self.wd / "ck" / "config.json").write_text("{}")
        return 0


def test_stages_run_in_order_then_are_skipped_and_times_recorded(tmp_path):
    r = load_recipe(_write(tmp_path, GOOD))
    wd = tmp_path / "wd"
    fake = FakeRunner(wd)
    res = run_recipe(r, "r.yaml", wd, runner=fake, log=lambda s: None)
    assert [c[0] for c in fake.calls] == ["mine", "train", "policy"]
    assert fake.calls[0] == ["mine", "--out", f"{wd}/a"]
    assert res["final"] == str(wd / "ck")
    assert set(json.loads((wd / "timings.json").read_text())) == {"a", "b", "c"}
    fake2 = FakeRunner(wd)
    run_recipe(r, "r.yaml", wd, runner=fake2, log=lambda s: None)
    assert [c[0] for c in fake2.calls] == ["policy"]  # a stage without `done` is idempotent and always runs


def test_an_interrupted_training_stage_resumes(tmp_path):
    r = load_recipe(_write(tmp_path, GOOD))
    wd = tmp_path / "wd"
    (wd / "a").mkdir(parents=True)
    (wd / "a" / "stats.json").write_text("{}")
    (wd / "ck" / "train_state").mkdir(parents=True)
    (wd / "ck" / "train_state" / "state.json").write_text("{}")
    rows = plan(r, "r.yaml", wd)
    assert [x["done"] for x in rows] == [True, False, False]
    assert rows[1]["which"] == "resume" and rows[1]["argv"][-1] == "--resume"
    fake = FakeRunner(wd)
    run_recipe(r, "r.yaml", wd, runner=fake, log=lambda s: None)
    assert fake.calls[0][0] == "train" and fake.calls[0][-1] == "--resume"


def test_a_failing_stage_stops_the_recipe_and_names_itself(tmp_path):
    r = load_recipe(_write(tmp_path, GOOD))
    wd = tmp_path / "wd"
    fake = FakeRunner(wd, fail_on="train")
    with pytest.raises(RecipeError, match="stage b failed with exit status 3"):
        run_recipe(r, "r.yaml", wd, runner=fake, log=lambda s: None)
    assert [c[0] for c in fake.calls] == ["mine", "train"]
    assert is_done(r.stages[0], wd) and not is_done(r.stages[1], wd)
    with pytest.raises(RecipeError, match=r"did not write a/stats\.json"):
        run_recipe(r, "r.yaml", tmp_path / "wd2", runner=FakeRunner(tmp_path / "wd2", write=False), log=lambda s: None)


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("format: lime_sim.recipe/1", "format: other/2"), "format"),
    (lambda t: t.replace("name: b\n", "name: a\n"), "appears twice"),
    (lambda t: t.replace("minutes: 2", "minutes: 2\n    colour: red"), "stages.1.colour"),
    (lambda t: t.replace("done: a/stats.json", "done: /etc/passwd"), "inside the workdir"),
    (lambda t: t.replace("done: a/stats.json", "done: ../../x"), "inside the workdir"),
    (lambda t: t.replace("resume_args: --resume", "resume_args: --resume\n    resume: train --resume"), "not both"),
    (lambda t: t.replace("    resume_if: ck/train_state/state.json\n", ""), "resume_if goes with"),
    (lambda t: t.replace("name: a\n", "name: A B\n"), "lower-case"),
    (lambda t: "- just\n- a list\n", "a recipe is a mapping"),
    (lambda t: "a: &x [1, *x]\n", "recursive alias"),
])
def test_bad_recipes_are_refused_with_file_and_key(tmp_path, edit, message):
    p = _write(tmp_path, edit(GOOD))
    with pytest.raises(RecipeError, match=message) as e:
        load_recipe(p)
    assert str(p) in str(e.value)


def test_unknown_placeholder_missing_file_and_binary_file(tmp_path):
    r = load_recipe(_write(tmp_path, GOOD.replace("{workdir}/a\n", "{workdir}/{where}\n", 1)))
    with pytest.raises(RecipeError, match=r"stage a: unknown placeholder \{where\}"):
        plan(r, "r.yaml", tmp_path)
    with pytest.raises(RecipeError, match="no such recipe file"):
        load_recipe(tmp_path / "nope.yaml")
    b = tmp_path / "bin.yaml"
    b.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(RecipeError, match="not UTF-8"):
        load_recipe(b)


def _is_group(cmd) -> bool:
    return hasattr(cmd, "resolve_command")


def _rest(ctx) -> list[str]:
    prot = getattr(ctx, "_protected_args", None)
    if prot is None:
        prot = getattr(ctx, "protected_args", [])
    return [*prot, *ctx.args]


def _check_cli_args(argv: list[str]) -> None:
    """Parse ``lime-sim ARGV`` with the real command tree (options and types checked), invoking nothing."""
    from lime_sim.cli.main import app

    cmd = get_command(app)
    ctx = cmd.make_context("lime-sim", list(argv))
    args = _rest(ctx)
    while _is_group(cmd) and args:
        name, sub, rest = cmd.resolve_command(ctx, args)
        assert sub is not None, argv
        cmd = sub
        ctx = cmd.make_context(name or "", rest, parent=ctx)
        args = _rest(ctx) if _is_group(cmd) else []


def test_the_command_checker_refuses_unknown_options_and_commands():
    for bad in (["navigate", "--no-such-flag"], ["train", "--steps", "many"], ["no-such-command"],
                ["policy", "sampling"]):
        with pytest.raises(UsageError):
            _check_cli_args(bad)
    _check_cli_args(["mine", "--split", "val", "--scenes", "2", "--out", "x"])


@pytest.mark.parametrize("path", RECIPES, ids=lambda p: p.name)
def test_every_stage_of_the_shipped_recipes_is_a_valid_command(path, tmp_path):
    r = load_recipe(path)
    rows = plan(r, path, tmp_path / "wd")
    assert rows and not any(x["done"] for x in rows)
    for x in rows:
        try:
            _check_cli_args(x["argv"])
        except UsageError as e:
            raise AssertionError(f"{path.name}: stage {x['name']}: {e.format_message()}") from None
    assert (tmp_path / "wd" / r.final).parts[-2:] == Path(r.final).parts[-2:]


def test_the_shipped_recipe_dry_run_lists_every_stage(tmp_path):
    from typer.testing import CliRunner

    from lime_sim.cli.main import app

    res = CliRunner().invoke(app, ["train", "recipe", str(REPO / "recipes" / "lime-small.yaml"), "--dry-run",
                                   "--workdir", str(tmp_path)])
    assert res.exit_code == 0, res.output
    r = load_recipe(REPO / "recipes" / "lime-small.yaml")
    for s in r.stages:
        assert f"] {s.name} ({s.minutes:.1f} min, todo)" in res.output
    assert f"about {r.minutes:.0f} min" in res.output and not (tmp_path / "timings.json").exists()


@pytest.mark.slow  # about 27 s of real subprocesses; .ci/run runs it after `make test`
def test_the_tiny_recipe_runs_end_to_end(tmp_path):
    """Real `lime-sim` subprocesses: two mines, a short training run, the sampling temperature, the report."""
    from lime_sim.policy.checkpoint import load_checkpoint

    r = load_recipe(REPO / "recipes" / "tiny.yaml")
    wd = tmp_path / "wd"
    logs: list[str] = []
    res = run_recipe(r, REPO / "recipes" / "tiny.yaml", wd, workers=1, threads=1, ship=tmp_path / "ship", log=logs.append)
    assert all(not s["skipped"] for s in res["stages"])
    model = load_checkpoint(res["final"])
    assert model is not None
    report = (wd / "ckpt" / "tiny" / "TRAINING_REPORT.md").read_text()
    assert "lime-sim train recipe" in report and "tiny.yaml" in report
    for s in r.stages[:-1]:  # every stage before the report has its row in the report's time table
        assert f"| {s.name} |" in report, s.name
    assert (tmp_path / "ship" / "model.safetensors").is_file() and (tmp_path / "ship" / "TRAINING_REPORT.md").is_file()
    res2 = run_recipe(r, REPO / "recipes" / "tiny.yaml", wd, workers=1, threads=1, log=logs.append)
    assert [s["name"] for s in res2["stages"] if not s["skipped"]] == ["sampling"]


@pytest.mark.parametrize("args, message", [
    (["--width", "0"], "--width"),
    (["--width", "40"], "multiple of 32"),
    (["--depth", "0"], "--depth"),
])
def test_train_refuses_bad_sizes_before_loading_data(tmp_path, args, message):
    from typer.testing import CliRunner

    from lime_sim.cli.main import app

    res = CliRunner().invoke(app, ["train", "--data", str(tmp_path), "--out", str(tmp_path / "ck"), "--steps", "1", *args])
    assert res.exit_code == 2 and message in " ".join(res.output.split()), res.output
    assert not (tmp_path / "ck").exists()
