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


#: Command modules: each ``lime_sim/cli/<module>.py`` exposes either ``app`` (a Typer group added
#: under ``name``) or ``register(app)`` (adds top-level commands). Missing modules are skipped so
#: sub-packages can land independently.
GROUPS = [
    ("scenes", "scenes"), ("policy", "policy"), ("perf", "perf"), ("run", None), ("data", None),
    ("train", None), ("evaluate", "evaluate"), ("scan", None), ("navigate", None), ("serve", None), ("view", None),
]


def _add_groups() -> None:
    import importlib

    for module, name in GROUPS:
        try:
            mod = importlib.import_module(f"lime_sim.cli.{module}")
        except ModuleNotFoundError as e:
            if e.name == f"lime_sim.cli.{module}":
                continue
            raise
        if hasattr(mod, "register"):
            mod.register(app)
        else:
            app.add_typer(mod.app, name=name or module)


_add_groups()

if __name__ == "__main__":
    app()
