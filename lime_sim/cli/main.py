"""The ``lime-sim`` command: thin wrappers that parse, build a config and call a function.

Sub-command groups live in their own modules (``lime_sim/cli/<group>.py``) and are imported lazily
inside each command so ``lime-sim --help`` stays fast and heavy dependencies load only when used.
"""

from __future__ import annotations

from typing import Any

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
    verbose: bool = typer.Option(False, "--verbose", help="Let the simulators' native output (PyBullet's build line, "
                                 "EGL and OpenGL device messages) through to the terminal; it is hidden by default."),
) -> None:
    """lime_sim command line."""
    import os

    if verbose:
        os.environ["LIME_SIM_VERBOSE"] = "1"  # read by the backends, inherited by worker processes
    elif not os.environ.get("LIME_SIM_VERBOSE"):
        _hide_native_stdout()


def _hide_native_stdout() -> None:
    """Send file descriptor 1 to /dev/null and keep Python's stdout on a duplicate of the real one.

    PyBullet's C code prints its chatter (``ven = Mesa/X.org``, ``Destroy EGL OpenGL window.`` at exit, ...) to
    descriptor 1 at moments no wrapper sees (first render, process exit); everything the command itself prints
    goes through ``sys.stdout`` and still reaches the terminal or the pipe. Only for the real stdout of a process
    (not under a test runner's captured stream)."""
    import io
    import os
    import sys

    out: Any = sys.stdout
    if out is None or id(out) != id(sys.__stdout__) or getattr(_hide_native_stdout, "done", False):
        return
    try:
        fd = out.fileno()
    except (AttributeError, OSError, ValueError):
        return
    if fd != 1:
        return
    out.flush()
    real = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.close(null)
    sys.stdout = io.TextIOWrapper(os.fdopen(real, "wb", buffering=0), encoding=out.encoding, errors=out.errors,
                                  line_buffering=True, write_through=True)
    _hide_native_stdout.done = True  # type: ignore[attr-defined]


#: Command modules: each ``lime_sim/cli/<module>.py`` exposes either ``app`` (a Typer group added
#: under ``name``) or ``register(app)`` (adds top-level commands). Missing modules are skipped so
#: sub-packages can land independently.
GROUPS = [
    ("scenes", "scenes"), ("policy", "policy"), ("perf", "perf"), ("run", None), ("data", None),
    ("train", None), ("evaluate", "evaluate"), ("scan", None), ("navigate", None), ("serve", None), ("view", None),
    ("mission", None), ("verifier", None),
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
