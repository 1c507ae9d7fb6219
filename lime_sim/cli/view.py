"""``lime-sim view RUN_DIR``: a 3-D replay of one episode of a run folder as a Rerun recording."""

from __future__ import annotations

import typer

from lime_sim.cli.options import fail


def register(app: typer.Typer) -> None:
    @app.command("view")
    def view(
        run_dir: str = typer.Argument(..., help="Run folder (of lime-sim run, scan, demo, evaluate or navigate)."),
        episode: int = typer.Option(0, "--episode", help="Episode id within the run folder."),
        out: str = typer.Option(None, "--out", help="Recording to write (default RUN_DIR/recording.rrd for a one-episode "
                                                    "run, else RUN_DIR/episodes/ep_XXXXX/recording.rrd)."),
        spawn: bool = typer.Option(False, "--spawn", help="Also open the Rerun viewer (needs a display)."),
    ) -> None:
        """Write a Rerun recording (.rrd) of one episode from the run folder's own records, no re-simulation.

        Timeline "step": the hand camera with its frames (and depth), every sampled and the chosen target frustum, the gain text, the camera and base paths, the scan's growing reconstruction, the scene and its target. Open it with `rerun FILE.rrd`.

        Exits 2 on a missing or non-run folder or an episode it does not have, 1 when rerun-sdk or (with --spawn) a viewer is not available.
        """
        from lime_sim.tasks.replay import ViewError, ViewerUnavailable, write_recording

        try:
            s = write_recording(run_dir, episode, out, spawn)
        except ViewError as e:
            fail(str(e))
        except ViewerUnavailable as e:
            fail(f"{e}", code=1)
        for w in s["warnings"]:
            typer.echo(f"warning: {w}", err=True)
        typer.echo(f"recording: {s['out']}  ({s['kind']}, episode {s['episode']}, {s['steps']} steps; open it with `rerun {s['out']}`)")
