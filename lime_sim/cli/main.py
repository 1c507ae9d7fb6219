"""The ``lime-sim`` command: thin wrappers that parse, build a config and call a function.

Sub-command groups live in their own modules (``lime_sim/cli/<group>.py``) and are imported lazily
inside each command so ``lime-sim --help`` stays fast and heavy dependencies load only when used.
"""

from __future__ import annotations

import typer

from lime_sim import __version__

app = typer.Typer(
    name="lime-sim",
    help="lime_sim: a sandbox for intent-conditioned camera motion (LIME) with a legged robot.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"lime-sim {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version and exit."),
) -> None:
    """lime_sim command line."""


def _add_groups() -> None:
    from lime_sim.cli import perf, scenes

    app.add_typer(scenes.app, name="scenes")
    app.add_typer(perf.app, name="perf")
    try:
        from lime_sim.cli import policy
    except ImportError:  # the policy group arrives with the policy sub-package
        return
    app.add_typer(policy.app, name="policy")


_add_groups()

if __name__ == "__main__":
    app()
