"""Options shared by several commands (not a command group itself)."""

from __future__ import annotations

from typing import NoReturn

import typer

BACKEND_HELP = "Simulator backend: pybullet or sapien."


def fail(message: str, code: int = 2) -> NoReturn:
    """The CLI's one error exit: ``error: message`` on stderr, no traceback, exit status ``code``.

    The exit policy of every command: 2 for bad input (the default), 1 when the work itself failed (every
    episode of a run errored, a checkpoint could not be read), 0 otherwise; a partial failure is a printed
    warning, not an exit status."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def backend_option(name: str) -> str:
    """``--backend`` callback: an unknown name is a usage error with "did you mean", not a traceback."""
    from lime_sim.world.backend import check_backend_name

    try:
        return check_backend_name(name)
    except ValueError as e:
        raise typer.BadParameter(str(e)) from None


def _registered(registry, name: str, hint: str) -> str:
    """``name`` when ``registry`` has it; else a usage error carrying the registry's "did you mean"."""
    try:
        registry.get(name)
    except KeyError as e:
        raise typer.BadParameter(str(e), param_hint=hint) from None
    return name


def check_policy(name: str, hint: str = "--policy") -> str:
    from lime_sim.policy import POLICIES, policy_names

    policy_names()  # registers the built-in policies
    return _registered(POLICIES, name, hint)


def check_strategy(name: str, hint: str = "--strategy") -> str:
    from lime_sim.selection import STRATEGIES

    return _registered(STRATEGIES, name, hint)


def check_judge(name: str, hint: str = "--judge") -> str:
    import lime_sim.tasks  # noqa: F401  (registers the task judges)
    from lime_sim.tasks.components import JUDGES

    return _registered(JUDGES, name, hint)


def check_lime_checkpoint(ckpt: str | None, hint: str = "--ckpt") -> None:
    """The LIME checkpoint a command will load (``None``: the shipped one), loaded as the policy would and its
    weights checked finite, before any run folder exists: a usage error naming the folder and what is wrong
    (missing, truncated, corrupted, wrong shapes, a bad config.json, NaN weights)."""
    from lime_sim.policy.checkpoint import CheckpointError, verify_checkpoint
    from lime_sim.policy.lime import DEFAULT_CHECKPOINT

    if ckpt is None and not (DEFAULT_CHECKPOINT / "config.json").is_file():
        fail(f"no shipped LIME checkpoint at {DEFAULT_CHECKPOINT}; train one (`lime-sim train`) and pass {hint} DIR")
    try:
        verify_checkpoint(ckpt or DEFAULT_CHECKPOINT)
    except (CheckpointError, OSError, ValueError) as e:
        fail(f"{hint} {ckpt or DEFAULT_CHECKPOINT}: not a usable LIME checkpoint: {e}")
