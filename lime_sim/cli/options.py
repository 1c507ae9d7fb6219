"""Options shared by several commands (not a command group itself)."""

from __future__ import annotations

import typer

BACKEND_HELP = "Simulator backend: pybullet or sapien."


def backend_option(name: str) -> str:
    """``--backend`` callback: an unknown name is a usage error with "did you mean", not a traceback."""
    from lime_sim.world.backend import check_backend_name

    try:
        return check_backend_name(name)
    except ValueError as e:
        raise typer.BadParameter(str(e)) from None
