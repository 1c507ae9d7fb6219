"""The thin client of the policy server and the ``remote`` policy (``--policy remote@HOST:PORT``).

:class:`PolicyClient` speaks the protocol (see :mod:`lime_sim.serve.server`) without importing any
model: numpy, msgpack and websockets only. :class:`RemotePolicy` is a :class:`CameraMotionPolicy`
whose ``propose`` sends the observation parts the served policy reads, the intent, ``n`` and the full
state of the caller's generator, and sets the generator to the state the server returns, so the
episode continues exactly as after a local call. It advertises what the served policy advertises
(``name``, ``privileged``). Every failure (refused, timed out, dropped, rejected) raises
:class:`RemotePolicyError` naming the address; nothing waits longer than the configured time-outs.
One connection per process and address is kept and reused across episodes (and opened again when the
server closed it, e.g. after its idle timeout). A server started with a token is sent it as
``Authorization: Bearer TOKEN``: the ``token`` argument or config field, else the environment variable
``LIME_SIM_SERVE_TOKEN``.
"""

from __future__ import annotations

import builtins
import functools
import itertools
import os
import threading
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from lime_sim.observation import Observation
from lime_sim.policy.base import POLICIES, PolicyConfig, Proposal, check_request
from lime_sim.serve import wire
from lime_sim.serve.wire import TOKEN_ENV


class RemotePolicyError(RuntimeError):
    """A remote propose failed: the server is unreachable, too slow, gone, or rejected the request.

    ``address``: HOST:PORT; ``code``: the server's error code (400, 413, 422, 500, ...) when it
    answered with one, the HTTP status of a refused handshake (401: no or wrong token, 403: Origin
    not allowed), 503 when the server was full, else None.
    """

    def __init__(self, address: str, what: str, code: int | None = None) -> None:
        super().__init__(f"remote policy at {address}: {what}")
        self.address, self.what, self.code = address, what, code


def parse_address(address: str) -> tuple[str, str]:
    """``HOST:PORT`` / ``[IPv6]:PORT`` / ``ws://HOST:PORT[/path]`` → (websocket URI, HOST:PORT)."""
    from urllib.parse import urlsplit

    a = address.strip()
    uri = a if a.startswith(("ws://", "wss://")) else f"ws://{a}"
    try:
        u = urlsplit(uri)
        port = u.port
    except ValueError as e:
        raise ValueError(f"bad server address {address!r}: {e}") from None
    if not u.hostname or port is None or not 0 < port < 65536:
        raise ValueError(f"bad server address {address!r}: give HOST:PORT, e.g. 127.0.0.1:8765")
    return uri, u.netloc


def _extras(extras: dict, omitted: set[str], label: str) -> dict:
    out = {}
    for k, v in extras.items():
        try:
            out[k] = wire.to_wire(v, f"extras[{k!r}]")
        except TypeError as e:
            if k not in omitted:  # say it once per client
                omitted.add(k)
                warnings.warn(f"remote policy at {label}: observation.extras[{k!r}] is not sent ({e})", stacklevel=4)
    return out


def encode_observation(obs: Observation, fields: tuple[str, ...] | list[str], omitted: set[str] | None = None,
                       label: str = "") -> dict:
    """The ``obs`` map of a request: ``intrinsics``, ``T_world_cam`` and the listed ``fields``."""
    K = obs.intrinsics
    out: dict[str, Any] = {"intrinsics": [int(K.width), int(K.height), float(K.fx), float(K.fy), float(K.cx), float(K.cy)],
                           "T_world_cam": wire.to_wire(np.asarray(obs.T_world_cam))}
    for f in fields:
        if f == "extras":
            out["extras"] = _extras(obs.extras or {}, set() if omitted is None else omitted, label)
        else:
            out[f] = wire.to_wire(np.asarray(getattr(obs, f)))
    return out


@functools.lru_cache(maxsize=1)
def _connect_kwargs() -> dict:
    """Options only newer websockets releases know: no HTTP proxy from the environment (15+), the
    connection object itself rather than a context manager (17+)."""
    import inspect

    from websockets.sync.client import connect

    params = inspect.signature(connect).parameters
    return {**({"proxy": None} if "proxy" in params else {}), **({"legacy": True} if "legacy" in params else {}),
            "headers": "additional_headers" if "additional_headers" in params else "extra_headers"}


def _tune(ws: Any, send_timeout_s: float) -> None:
    """Bound every send by ``send_timeout_s`` (SO_SNDTIMEO: no watchdog thread, no per-request cost) and read
    large messages in large chunks (fewer wake-ups of websockets' reader thread)."""
    import socket
    import struct

    ws.recv_bufsize = 1 << 20
    sec = int(send_timeout_s)
    try:
        ws.socket.setsockopt(socket.SOL_SOCKET, socket.SO_SNDTIMEO,
                             struct.pack("ll", sec, int((send_timeout_s - sec) * 1e6)))
    except (OSError, AttributeError, struct.error):  # platforms without it keep the blocking send
        pass


def _is_timeout(exc: BaseException | None) -> bool:
    import errno

    return isinstance(exc, TimeoutError | BlockingIOError) or getattr(exc, "errno", None) in (errno.EAGAIN, errno.EWOULDBLOCK)


class PolicyClient:
    """One websocket connection to a ``lime-sim serve`` server (thread-safe: requests take turns).

    connect_timeout_s bounds the TCP connect, the websocket handshake and the server's hello;
    timeout_s bounds sending one request and receiving its reply; token: the server's token (default:
    the environment variable ``LIME_SIM_SERVE_TOKEN``, if set; none is sent otherwise).
    """

    def __init__(self, address: str, connect_timeout_s: float = 10.0, timeout_s: float = 60.0,
                 token: str | None = None) -> None:
        for name, v in (("connect_timeout_s", connect_timeout_s), ("timeout_s", timeout_s)):
            if not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
                raise ValueError(f"PolicyClient.{name} must be a positive number of seconds, got {v!r}")
        self.uri, self.label = parse_address(address)
        self._token = resolve_token(token)
        self.connect_timeout_s, self.timeout_s = float(connect_timeout_s), float(timeout_s)
        self.hello: dict = {}
        self._ws: Any = None
        self._used = False
        self._ids = itertools.count(1)
        self._lock = threading.Lock()
        self._omitted: set[str] = set()
        with self._lock:
            self._connect()

    # -------------------------------------------------------------------------------- connection
    def _fail(self, what: str, code: int | None = None) -> RemotePolicyError:
        return RemotePolicyError(self.label, what, code)

    def _drop(self) -> None:
        ws, self._ws = self._ws, None
        if ws is not None:
            try:
                ws.close()
            except Exception:
                pass

    def _connect(self) -> None:
        from websockets.exceptions import ConnectionClosed, InvalidHandshake, InvalidStatus, InvalidURI
        from websockets.sync.client import connect

        self._drop()
        t = self.connect_timeout_s
        kwargs = dict(_connect_kwargs())
        headers = {"Authorization": f"Bearer {self._token}"} if self._token else None
        kwargs[kwargs.pop("headers")] = headers
        try:
            ws = connect(self.uri, open_timeout=t, close_timeout=min(t, 2.0), compression=None, max_size=None,
                         ping_interval=None, **kwargs)
        except ConnectionRefusedError:
            raise self._fail("connection refused (is `lime-sim serve` running there?)") from None
        except TimeoutError:
            raise self._fail(f"no connection within the connect timeout of {t:g} s") from None
        except InvalidStatus as e:
            raise self._refused(e) from None
        except (InvalidHandshake, InvalidURI) as e:
            raise self._fail(f"not a lime-sim policy server ({type(e).__name__}: {e})") from None
        except OSError as e:
            raise self._fail(f"cannot connect: {e}") from None
        try:
            hello = wire.unpack(ws.recv(timeout=t))
        except TimeoutError:
            ws.close()
            raise self._fail(f"no hello from the server within the connect timeout of {t:g} s") from None
        except ConnectionClosed as e:
            ws.close()
            rcvd = e.rcvd
            if rcvd is not None and rcvd.code == 1013:
                raise self._fail(f"the server refused the connection ({rcvd.reason or 'try again later'})", 503) from None
            how = f"code {rcvd.code} {rcvd.reason}".strip() if rcvd is not None else "no close frame"
            raise self._fail(f"the server closed the connection before its hello ({how})") from None
        except (OSError, wire.WireError) as e:
            ws.close()
            raise self._fail(f"the server did not greet ({type(e).__name__}: {e})") from None
        if not isinstance(hello, dict) or hello.get("type") != "hello":
            ws.close()
            raise self._fail("not a lime-sim policy server (no hello)")
        if hello.get("protocol") != wire.PROTOCOL:
            ws.close()
            raise self._fail(f"protocol {hello.get('protocol')!r}, this client speaks {wire.PROTOCOL}")
        _tune(ws, self.timeout_s)
        self.hello, self._ws, self._used = hello, ws, False

    def _refused(self, e: Any) -> RemotePolicyError:
        """The error for a handshake the server answered with an HTTP status instead of a websocket."""
        status = getattr(getattr(e, "response", None), "status_code", None)
        body = getattr(getattr(e, "response", None), "body", b"") or b""
        said = bytes(body).decode("utf-8", "replace").strip()[:300] if isinstance(body, bytes | bytearray) else ""
        if status == 401:
            hint = (f"give the server's token (the token field, or the environment variable {TOKEN_ENV})"
                    if not self._token else "the token sent is not the server's")
            return self._fail(f"the server wants a token: {hint} ({said or 'HTTP 401'})", 401)
        if status == 403:
            return self._fail(f"the server refused this client ({said or 'HTTP 403'})", 403)
        return self._fail(f"not a lime-sim policy server (HTTP {status}{': ' + said if said else ''})",
                          status if isinstance(status, int) else None)

    def close(self) -> None:
        with self._lock:
            self._drop()

    def __enter__(self) -> PolicyClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ----------------------------------------------------------------------------------- request
    def request(self, message: dict) -> dict:
        """Send one request map, return the reply map; :class:`RemotePolicyError` for any failure or error reply."""
        from websockets.exceptions import ConnectionClosed

        limit = (self.hello.get("limits") or {}).get("max_bytes")
        with self._lock:
            rid = next(self._ids)
            data = wire.pack({**message, "id": rid})
            if isinstance(limit, int) and len(data) > limit:
                raise self._fail(f"request of {len(data)} bytes exceeds the server's limit of {limit} bytes", 413)
            for attempt in (0, 1):
                if self._ws is None:
                    self._connect()
                ws, reused = self._ws, self._used
                try:
                    ws.send(data)
                    raw = ws.recv(timeout=self.timeout_s)
                    break
                except TimeoutError:
                    self._drop()  # a late reply must never be read as the next one
                    raise self._fail(f"no reply within the time-out of {self.timeout_s:g} s "
                                     "(the server is busy, stuck or unreachable)") from None
                except ConnectionClosed as e:
                    self._drop()
                    if _is_timeout(e.__cause__):  # SO_SNDTIMEO: the server stopped reading
                        raise self._fail(f"could not send the request within the time-out of {self.timeout_s:g} s "
                                         "(the server is stuck or unreachable)") from None
                    rcvd = e.rcvd
                    if rcvd is not None and rcvd.code == 1009:
                        raise self._fail(f"the server closed the connection: request too large ({rcvd.reason or 1009})",
                                         413) from None
                    if attempt == 0 and reused:  # a stale connection (server restarted, idle drop): once more, afresh
                        continue
                    how = f"code {rcvd.code} {rcvd.reason}".strip() if rcvd is not None else "no close frame"
                    raise self._fail(f"the server dropped the connection ({how})") from None
                except OSError as e:
                    self._drop()
                    if attempt == 0 and reused:
                        continue
                    raise self._fail(f"connection lost ({type(e).__name__}: {e})") from None
            self._used = True
        if isinstance(raw, str):
            raise self._fail(f"unexpected text reply: {raw[:200]!r}")
        try:
            reply = wire.unpack(raw)
        except wire.WireError as e:
            raise self._fail(f"unreadable reply ({e})") from None
        if not isinstance(reply, dict):
            raise self._fail("unreadable reply (not a map)")
        if reply.get("id") not in (rid, None):
            with self._lock:
                self._drop()
            raise self._fail(f"reply to request {reply.get('id')!r} received for request {rid}; connection reset")
        err = reply.get("error")
        if err is not None:
            code = err.get("code") if isinstance(err, dict) else None
            msg = err.get("message") if isinstance(err, dict) else err
            raise self._fail(f"rejected the request ({code}): {msg}", code if isinstance(code, int) else None)
        return reply

    def info(self) -> dict:
        """The server's hello, asked again."""
        return self.request({"type": "info"})

    def propose(self, observation: Observation, intent: str, n_samples: int, rng: np.random.Generator | None = None,
                seed: int | None = None, fields: tuple[str, ...] | list[str] | None = None) -> Proposal:
        """A remote ``propose``: with ``rng`` its state travels and comes back (``rng`` advances as locally);
        with ``seed`` the server uses ``numpy.random.default_rng(seed)``.

        ``fields``: the observation parts to send (default: what the server's policy reads).
        ``Proposal.info["remote"]`` holds the round trip's ``rtt_ms`` and the server's ``server_ms``.
        """
        if (rng is None) == (seed is None):
            raise ValueError("give exactly one of rng and seed")
        fields = list(self.hello.get("policy", {}).get("fields", ("rgb", "depth", "seg", "extras"))) if fields is None else fields
        t0 = time.perf_counter()
        msg: dict[str, Any] = {"type": "propose", "obs": encode_observation(observation, fields, self._omitted, self.label),
                               "intent": intent, "n": int(n_samples)}
        if rng is not None:
            try:
                msg["rng"] = wire.rng_state(rng)
            except TypeError as e:
                raise self._fail(str(e)) from None
        else:
            msg["seed"] = int(seed)  # type: ignore[arg-type]
        reply = self.request(msg)
        rtt = (time.perf_counter() - t0) * 1e3
        p: Any = reply.get("proposal")
        try:
            info = dict(p.get("info") or {})
            info["remote"] = {"address": self.label, "rtt_ms": rtt, "server_ms": reply.get("server_ms", {}),
                              **({"info_omitted": p["info_omitted"]} if p.get("info_omitted") else {})}
            prop = Proposal(T_cam_target=p["T_cam_target"], gain_text=p.get("gain_text"), ms_total=float(p.get("ms_total", 0.0)),
                            ms_encode=float(p.get("ms_encode", 0.0)), ms_gain=float(p.get("ms_gain", 0.0)),
                            ms_head=float(p.get("ms_head", 0.0)), stop=bool(p.get("stop", False)), info=info)
            if rng is not None:
                rng.bit_generator.state = reply["rng"]
        except (AttributeError, KeyError, TypeError, ValueError) as e:
            raise self._fail(f"malformed proposal in the reply ({type(e).__name__}: {e})") from None
        for cat, text in reply.get("warnings") or ():
            c = getattr(builtins, str(cat), None)
            warnings.warn(f"{text} (remote policy at {self.label})",
                          c if isinstance(c, type) and issubclass(c, Warning) else UserWarning, stacklevel=3)
        return prop


# ------------------------------------------------------------------------------ remote policy
_CLIENTS: dict[tuple, PolicyClient] = {}
_CLIENTS_LOCK = threading.Lock()


def resolve_token(token: str | None) -> str | None:
    """``token``, else the environment variable ``LIME_SIM_SERVE_TOKEN``; None when neither is set (or empty)."""
    if not token:
        token = os.environ.get(TOKEN_ENV) or None
    return None if token is None else wire.check_token(token)


def shared_client(address: str, connect_timeout_s: float = 10.0, timeout_s: float = 60.0,
                  token: str | None = None) -> PolicyClient:
    """This process's connection to ``address`` (opened on first use; reopened when it was closed)."""
    token = resolve_token(token)
    key = (os.getpid(), address, float(connect_timeout_s), float(timeout_s), token)
    with _CLIENTS_LOCK:
        for k in [k for k in _CLIENTS if k[0] != key[0]]:  # inherited through fork: not ours to use or close
            del _CLIENTS[k]
        c = _CLIENTS.get(key)
        if c is None:
            c = _CLIENTS[key] = PolicyClient(address, connect_timeout_s, timeout_s, token)
        return c


@POLICIES.register("remote")
@dataclass
class RemotePolicyConfig(PolicyConfig):
    """A policy served by ``lime-sim serve`` (``--policy remote@HOST:PORT``).

    address: HOST:PORT (or ws://HOST:PORT); connect_timeout_s: connect + handshake + hello;
    timeout_s: one request's send and reply (LIME on a CPU takes ~0.1–0.3 s); token: the server's
    token (default: the environment variable ``LIME_SIM_SERVE_TOKEN``). Prefer the variable: a token
    given here is saved with the run's config like any other field.
    """

    spec_field: ClassVar[str | None] = "address"
    spec_metavar: ClassVar[str] = "HOST:PORT"
    needs_server: ClassVar[bool] = True

    address: str = "127.0.0.1:8765"
    connect_timeout_s: float = 10.0
    timeout_s: float = 60.0
    token: str | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        parse_address(self.address)
        if self.token is not None:
            resolve_token(self.token)
        for name in ("connect_timeout_s", "timeout_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
                raise ValueError(f"RemotePolicyConfig.{name} must be a positive number of seconds, got {v!r}")

    def build(self) -> RemotePolicy:
        return RemotePolicy(self)


class RemotePolicy:
    """A :class:`CameraMotionPolicy` answered by a policy server; ``name`` and ``privileged`` are the served policy's."""

    def __init__(self, config: RemotePolicyConfig, client: PolicyClient | None = None) -> None:
        self.config = config
        self.client = client or shared_client(config.address, config.connect_timeout_s, config.timeout_s, config.token)
        meta = self.client.hello.get("policy") or {}
        self.name: str = str(meta.get("name", "remote"))
        self.privileged: bool = bool(meta.get("privileged", False))
        self.fields: tuple[str, ...] = tuple(meta.get("fields", ("rgb", "depth", "seg", "extras")))
        self.served_spec: str = str(meta.get("spec", self.name))
        self.address = self.client.label

    def propose(self, observation: Observation, intent: str, n_samples: int, rng: np.random.Generator) -> Proposal:
        """Validate and truncate like a local policy, then ask the server; ``rng`` advances as a local call would."""
        intent = check_request(observation, intent, n_samples, rng)
        return self.client.propose(observation, intent, int(n_samples), rng, fields=self.fields)
