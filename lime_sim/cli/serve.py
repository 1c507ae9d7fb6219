"""``lime-sim serve``: serve a registered policy over a websocket (see :mod:`lime_sim.serve`)."""

from __future__ import annotations

import typer

from lime_sim.cli.options import fail


def _serve_config(host: str, port: int, max_mb: float, max_samples: int, max_side: int, max_connections: int,
                  frame_timeout: float, idle_timeout: float, allow_origin: list[str] | None, token: str | None):
    """The server's limits; ``serve`` needs its optional dependencies (exit 2 with the extra to install)."""
    try:
        import msgpack  # noqa: F401
        import websockets  # noqa: F401
    except ModuleNotFoundError as e:
        fail(f"`lime-sim serve` needs {e.name}: pip install 'lime-sim[serve]'")
    from lime_sim.serve.server import ServeConfig

    try:
        return ServeConfig(host=host, port=port, max_bytes=int(max_mb * 2**20), max_samples=max_samples,
                           max_side=max_side, max_connections=max_connections, frame_timeout_s=frame_timeout,
                           idle_timeout_s=idle_timeout, allow_origins=tuple(allow_origin or ()), token=token or None)
    except ValueError as e:  # no token for a non-loopback host, a malformed token
        fail(str(e))


def _policy_server(policy: str, threads: int | None, cfg):
    """The server of ``--policy``, its checkpoint verified up front as every command that loads one does."""
    from lime_sim.policy.base import parse_policy_spec
    from lime_sim.registry import RegistryError
    from lime_sim.serve.server import PolicyServer

    try:
        name, params = parse_policy_spec(policy)
    except RegistryError as e:
        raise typer.BadParameter(str(e), param_hint="--policy") from None
    if threads is not None:
        if name == "lime":
            params["threads"] = threads
        else:
            import torch

            torch.set_num_threads(threads)
    if name == "lime":
        from lime_sim.policy.checkpoint import CheckpointError, verify_checkpoint
        from lime_sim.policy.lime import DEFAULT_CHECKPOINT

        ck = params.get("checkpoint")
        if ck is not None or (DEFAULT_CHECKPOINT / "config.json").is_file():
            try:
                verify_checkpoint(ck or DEFAULT_CHECKPOINT)
            except CheckpointError as e:
                fail(f"--policy {policy}: {e}")
    try:
        server = PolicyServer.from_spec(name, cfg, **params)
    except (OSError, ValueError, TypeError) as e:  # an unloadable checkpoint, a bad config
        fail(f"--policy {policy}: {e}")
    server.spec = policy
    return server


def serve(
    policy: str = typer.Option("lime", help="Policy to serve: any registered name; lime@CKPT_DIR picks a checkpoint."),
    host: str = typer.Option("127.0.0.1", help="Interface to listen on (0.0.0.0: every interface). Anything but a "
                             "loopback address (127.0.0.1, ::1, localhost) needs --token."),
    port: int = typer.Option(8765, min=0, max=65535, help="Port (0: any free port; the chosen one is printed)."),
    threads: int = typer.Option(None, min=1, help="torch threads of the served policy (default: leave torch's setting). "
                                "Bit-equal results with a local run need the same thread count on both sides."),
    max_mb: float = typer.Option(16.0, "--max-mb", min=0.001, help="Largest request in MiB (larger ones get error 413)."),
    max_samples: int = typer.Option(1024, min=1, help="Largest n per request."),
    max_side: int = typer.Option(4096, min=1, help="Largest image height or width in pixels."),
    max_connections: int = typer.Option(32, "--max-connections", min=1, help="Connections served at once. A further "
                                        "one is closed right after its handshake with code 1013 and the reason "
                                        "'server full' (the remote policy reports it); a worst-case stalled request "
                                        "holds up to 2 × --max-mb of memory per connection."),
    frame_timeout: float = typer.Option(30.0, "--frame-timeout", min=0.01, help="Seconds a request may take to arrive "
                                        "once its first bytes have: a client that starts sending and stalls is "
                                        "closed (code 1008) after about this long, so it cannot hold memory or a "
                                        "connection slot. Also bounds the handshake and each send to the client."),
    idle_timeout: float = typer.Option(600.0, "--idle-timeout", min=0.01, help="Seconds a connection may stay "
                                       "without a request before it is closed (code 1000); the remote policy "
                                       "reconnects by itself on its next request."),
    allow_origin: list[str] = typer.Option(None, "--allow-origin", help="A web origin allowed to connect, e.g. "
                                           "http://localhost:3000 (repeat the option or separate with commas; * "
                                           "allows any). Browsers send an Origin header with every websocket, "
                                           "native clients (the remote policy) do not: by default a handshake "
                                           "carrying one is refused (HTTP 403), so no web page you visit can drive "
                                           "the server."),
    token: str = typer.Option(None, "--token", envvar="LIME_SIM_SERVE_TOKEN", show_default=False,
                              help="Shared secret every client must send (header 'Authorization: Bearer TOKEN'; "
                              "the remote policy sends the LIME_SIM_SERVE_TOKEN variable of its environment, or its "
                              "token field); others get HTTP 401. Required unless --host is a loopback address. "
                              "Prefer the environment variable: a command line is visible to other users (ps)."),
    verbose: bool = typer.Option(False, "--verbose", help="Log every rejected request and closed connection."),
) -> None:
    """Answer propose requests for POLICY on ws://HOST:PORT until interrupted (Ctrl-C).

    Clients: `--policy remote@HOST:PORT` in any command, or lime_sim.serve.PolicyClient.
    """
    import logging

    cfg = _serve_config(host, port, max_mb, max_samples, max_side, max_connections, frame_timeout, idle_timeout,
                        allow_origin, token)
    from lime_sim.serve.server import READY

    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING, format="%(asctime)s %(name)s: %(message)s")
    server = _policy_server(policy, threads, cfg)
    try:
        server.bind()
    except OSError as e:
        fail(f"cannot listen on {host}:{port}: {e}")
    h = server.hello()["policy"]
    typer.echo(f"{READY}{server.address} ({policy}: name {h['name']}, reads {', '.join(h['fields'])}"
               f"{', privileged' if h['privileged'] else ''}{', token required' if cfg.token else ''})")
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    typer.echo(f"lime-sim serve: stopped after {server.requests} requests ({server.errors} rejected or failed, "
               f"{server.refused} connections refused, {server.closed_stalled} closed stalled)", err=True)


def register(app: typer.Typer) -> None:
    app.command("serve")(serve)
