"""The policy server: any registered policy behind a websocket, one msgpack request per propose.

``PolicyServer.from_spec("lime@CKPT")`` builds the policy as ``make_policy`` would; ``start()`` serves
it on a background thread (``serve_forever()`` in the foreground). :meth:`PolicyServer.handle` is the
whole request → reply function, transport-free, so it can be tested without a socket. Every reply is
one msgpack map; a rejected request gets ``{"error": {"code": 4xx/5xx, "message": ...}}`` and the
connection stays open. The request's rng is rebuilt from the bit-generator state it carries (or from
``seed`` like ``numpy.random.default_rng(seed)``) and its advanced state is sent back, so a remote
propose equals a local one bit for bit and leaves the caller's generator where a local call would.

Exposure (the server runs policies for whoever connects): at most ``max_connections`` connections are
served at once (further ones are closed with 1013 and a reason); a request that has begun arriving must be
complete within ``frame_timeout_s`` (else 1008: a stalled client cannot hold its half-sent request's memory),
and a connection without a request for ``idle_timeout_s`` is closed; a handshake carrying an ``Origin`` header
(every browser sends one) is refused with HTTP 403 unless the origin is allowed, so a web page cannot drive a
local server; with a ``token`` the handshake must carry ``Authorization: Bearer TOKEN`` (else HTTP 401), and
a token is required to listen on anything but a loopback address.
"""

from __future__ import annotations

import dataclasses
import functools
import hmac
import ipaddress
import json
import logging
import math
import os
import subprocess
import sys
import threading
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lime_sim.observation import Observation
from lime_sim.policy.base import MAX_INTENT_CHARS, CameraMotionPolicy, PolicyConfig, Proposal
from lime_sim.serve import wire
from lime_sim.serve.wire import (
    BAD_REQUEST,
    INTERNAL,
    PAYLOAD_TOO_LARGE,
    TOKEN_ENV,
    UNPROCESSABLE,
    UNSUPPORTED_MEDIA,
    check_token,
)

log = logging.getLogger("lime_sim.serve")

#: Observation parts a request may carry besides ``intrinsics`` and ``T_world_cam`` (always sent).
OBS_FIELDS = ("rgb", "depth", "seg", "extras")


#: Close codes of the connections the server ends itself (RFC 6455 §7.4.1).
CLOSE_IDLE = 1000  # normal: no request for idle_timeout_s (the remote client reconnects on its next request)
CLOSE_STALLED = 1008  # policy violation: a request began and was not complete within frame_timeout_s
CLOSE_BUSY = 1013  # try again later: max_connections are open


def is_loopback(host: str) -> bool:
    """Whether ``host`` is ``localhost`` or a loopback address (127.0.0.0/8, ::1): reachable from this machine only."""
    h = host.strip().strip("[]").lower()
    if h == "localhost":
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:  # a host name, or "" / "0.0.0.0"-like wildcards spelt otherwise
        return False


@dataclass(frozen=True)
class ServeConfig:
    """Where the server listens and what it accepts.

    max_bytes: largest request (bytes) answered, larger ones get 413 (up to 2× it; beyond, the
    websocket layer closes the connection with 1009); max_samples: largest ``n``; max_side: largest
    image height or width (pixels); max_intent_chars: longest intent (at most the policies' own cap).
    max_connections: connections served at once (further ones are closed with 1013);
    frame_timeout_s: a request that has begun arriving must be complete within it (else 1008);
    idle_timeout_s: a connection without a request for this long is closed (1000);
    keepalive_s: ping interval, and how long a pong may take before the connection is dropped;
    allow_origins: ``Origin`` header values accepted (``*``: any); a handshake with any other Origin
    gets HTTP 403, one without an Origin (native clients) is accepted; token: the secret a client must
    send as ``Authorization: Bearer TOKEN`` (HTTP 401 otherwise), required unless ``host`` is loopback.
    """

    host: str = "127.0.0.1"
    port: int = 8765
    max_bytes: int = 16 * 2**20
    max_samples: int = 1024
    max_side: int = 4096
    max_intent_chars: int = MAX_INTENT_CHARS
    max_connections: int = 32
    frame_timeout_s: float = 30.0
    idle_timeout_s: float = 600.0
    keepalive_s: float = 20.0
    allow_origins: tuple[str, ...] = ()
    token: str | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if not 0 <= self.port <= 65535:
            raise ValueError(f"ServeConfig.port must be 0..65535 (0: any free port), got {self.port}")
        for name in ("max_bytes", "max_samples", "max_side", "max_intent_chars", "max_connections"):
            if getattr(self, name) < 1:
                raise ValueError(f"ServeConfig.{name} must be ≥ 1, got {getattr(self, name)}")
        if self.max_intent_chars > MAX_INTENT_CHARS:
            raise ValueError(f"ServeConfig.max_intent_chars must be ≤ {MAX_INTENT_CHARS} (the policies' cap), "
                             f"got {self.max_intent_chars}")
        for name in ("frame_timeout_s", "idle_timeout_s", "keepalive_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"ServeConfig.{name} must be a positive number of seconds, got {v!r}")
        origins = (self.allow_origins,) if isinstance(self.allow_origins, str) else tuple(self.allow_origins)
        object.__setattr__(self, "allow_origins", tuple(
            o for o in (_origin(p) for v in origins for p in str(v).split(",")) if o))
        if self.token is not None:
            check_token(self.token)
        elif not is_loopback(self.host):
            raise ValueError(f"listening on {self.host!r} (not a loopback address) needs a token: anyone who can "
                             f"reach the port could run the policy. Give --token or set {TOKEN_ENV}")

    def limits(self) -> dict:
        return {"max_bytes": self.max_bytes, "max_samples": self.max_samples, "max_side": self.max_side,
                "max_intent_chars": self.max_intent_chars, "max_connections": self.max_connections,
                "frame_timeout_s": self.frame_timeout_s, "idle_timeout_s": self.idle_timeout_s,
                "token_required": self.token is not None}

    def origin_allowed(self, origin: str) -> bool:
        return "*" in self.allow_origins or _origin(origin) in self.allow_origins


def _origin(value: str) -> str:
    """An Origin as compared: trimmed, lower case, without a trailing slash."""
    return value.strip().rstrip("/").lower()


class _Reject(Exception):
    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code, self.message = code, message


def error_reply(code: int, message: str, rid: Any = None) -> bytes:
    return wire.pack({"id": rid, "error": {"code": int(code), "message": str(message)[:2000]}})


def _jsonable(obj: Any) -> Any:
    return json.loads(json.dumps(obj, default=str))


class PolicyServer:
    """Serves one policy; thread-safe (proposes run one at a time, decoding and validation in parallel)."""

    def __init__(self, policy: CameraMotionPolicy, spec: str | None = None, config: ServeConfig | None = None,
                 policy_config: PolicyConfig | None = None) -> None:
        self.policy = policy
        self.config = config or ServeConfig()
        self.spec = spec or getattr(policy, "name", type(policy).__name__)
        cls = type(policy_config) if policy_config is not None else PolicyConfig
        # the config's own fields (a config may read more than its class says: LIME with its verifier reads the depth)
        fields = tuple(getattr(policy_config if policy_config is not None else cls, "observation_fields", OBS_FIELDS))
        unknown = set(fields) - set(OBS_FIELDS)
        if unknown:
            raise ValueError(f"{cls.__name__}.observation_fields has unknown parts {sorted(unknown)} (known: {OBS_FIELDS})")
        self.fields = fields
        self.privileged = bool(getattr(cls, "privileged", False) or getattr(policy, "privileged", False))
        self.policy_config = policy_config
        from lime_sim.tasks.components import check_intent_text  # the CLI's own intent check

        self._check_intent = check_intent_text
        self._lock = threading.Lock()
        self._server: Any = None
        self._thread: threading.Thread | None = None
        self._open_lock = threading.Lock()
        self.open_connections = 0
        self.requests = 0
        self.errors = 0
        #: connections refused (origin, token, cap) and closed by the server (stalled, idle)
        self.refused = 0
        self.closed_stalled = 0
        self.closed_idle = 0

    @classmethod
    def from_spec(cls, spec: str, config: ServeConfig | None = None, **params: Any) -> PolicyServer:
        """Build the policy of ``spec`` (``lime``, ``lime@CKPT_DIR``, ``oracle``, ...) with extra config ``params``."""
        from lime_sim.policy.base import POLICIES, parse_policy_spec

        name, spec_params = parse_policy_spec(spec)
        pcls = POLICIES.get(name)
        try:
            pcfg = pcls(**{**spec_params, **params})
        except TypeError as e:
            fields = ", ".join(getattr(pcls, "__dataclass_fields__", {}))
            raise TypeError(f"bad config for policy {name!r}: {e} (fields: {fields})") from e
        return cls(pcfg.build(), spec, config, pcfg)

    # ---------------------------------------------------------------------------------- protocol
    def hello(self) -> dict:
        """What the server tells every client first: protocol, the policy's advertised properties, limits."""
        from lime_sim import __version__

        pc: Any = self.policy_config
        pcfg: dict[str, Any] = dataclasses.asdict(pc) if dataclasses.is_dataclass(pc) and not isinstance(pc, type) else {}
        return {
            "type": "hello", "protocol": wire.PROTOCOL, "server": f"lime_sim {__version__}",
            "policy": {"spec": self.spec, "name": str(getattr(self.policy, "name", self.spec)),
                       "privileged": self.privileged, "fields": list(self.fields),
                       "config": _jsonable({k: v for k, v in pcfg.items() if "token" not in k})},
            "limits": self.config.limits(),
        }

    def handle(self, message: bytes | str) -> bytes:
        """One request → one reply (msgpack bytes); never raises."""
        self.requests += 1
        rid = None
        try:
            t0 = time.perf_counter()
            if isinstance(message, str):
                raise _Reject(UNSUPPORTED_MEDIA, "text frame: send binary msgpack")
            if len(message) > self.config.max_bytes:
                raise _Reject(PAYLOAD_TOO_LARGE, f"request of {len(message)} bytes exceeds the server's limit of "
                                                 f"{self.config.max_bytes} bytes")
            try:
                req = wire.unpack(message)
            except wire.WireError as e:
                raise _Reject(BAD_REQUEST, str(e)) from None
            if not isinstance(req, dict):
                raise _Reject(BAD_REQUEST, f"a request is a map, got {type(req).__name__}")
            rid = req.get("id")
            if not isinstance(rid, int | str | None) or isinstance(rid, bool):
                rid = None
            kind = req.get("type", "propose")
            if not isinstance(kind, str):
                raise _Reject(BAD_REQUEST, f"type must be a string (propose, info), got {type(kind).__name__}")
            if kind == "info":
                return wire.pack({"id": rid, **self.hello()})
            if kind != "propose":
                raise _Reject(BAD_REQUEST, f"unknown request type {kind!r} (propose, info)")
            obs, intent, n, rng = self._parse(req)
            t1 = time.perf_counter()
            with self._lock:
                t2 = time.perf_counter()
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    try:
                        prop = self.policy.propose(obs, intent, n, rng)
                    except (ValueError, TypeError) as e:
                        raise _Reject(UNPROCESSABLE, f"{self.spec} refused the request: {e}") from None
                t3 = time.perf_counter()
            reply = {"id": rid, "proposal": self._proposal(prop), "rng": wire.rng_state(rng),
                     "warnings": [[w.category.__name__, str(w.message)] for w in caught],
                     "server_ms": {"decode": (t1 - t0) * 1e3, "queue": (t2 - t1) * 1e3, "propose": (t3 - t2) * 1e3}}
            return wire.pack(reply)
        except _Reject as e:
            self.errors += 1
            log.info("rejected a request (%d): %s", e.code, e.message)
            return error_reply(e.code, e.message, rid)
        except Exception as e:  # the policy (or its output) failed: report it, keep serving
            self.errors += 1
            log.exception("request failed")
            return error_reply(INTERNAL, f"{type(e).__name__}: {e}", rid)

    @staticmethod
    def _proposal(p: Proposal) -> dict:
        info, omitted = {}, []
        for k, v in (p.info or {}).items():
            try:
                info[str(k)] = wire.to_wire(v, f"info[{k!r}]")
            except TypeError:
                omitted.append(str(k))
        return {"T_cam_target": p.T_cam_target, "gain_text": p.gain_text, "ms_total": float(p.ms_total),
                "ms_encode": float(p.ms_encode), "ms_gain": float(p.ms_gain), "ms_head": float(p.ms_head),
                "stop": bool(p.stop), "info": info, "info_omitted": omitted}

    def _parse(self, req: dict) -> tuple[Observation, str, int, np.random.Generator]:
        cfg = self.config
        intent = req.get("intent")
        if not isinstance(intent, str):
            raise _Reject(BAD_REQUEST, f"intent must be a string, got {type(intent).__name__}")
        if not intent.strip():
            raise _Reject(BAD_REQUEST, "intent is empty")
        if len(intent) > cfg.max_intent_chars:
            raise _Reject(PAYLOAD_TOO_LARGE, f"intent of {len(intent)} characters exceeds {cfg.max_intent_chars}")
        try:
            self._check_intent(intent)
        except ValueError as e:
            raise _Reject(BAD_REQUEST, str(e)) from None
        n = req.get("n")
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise _Reject(BAD_REQUEST, f"n must be a positive integer, got {n!r}")
        if n > cfg.max_samples:
            raise _Reject(PAYLOAD_TOO_LARGE, f"n = {n} exceeds the server's limit of {cfg.max_samples} samples")
        if "rng" in req:
            try:
                rng = wire.generator_from_state(req["rng"])
            except wire.WireError as e:
                raise _Reject(BAD_REQUEST, str(e)) from None
        elif "seed" in req:
            seed = req["seed"]
            if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
                raise _Reject(BAD_REQUEST, f"seed must be a non-negative integer, got {seed!r}")
            rng = np.random.default_rng(seed)
        else:
            raise _Reject(BAD_REQUEST, "give rng (a bit-generator state) or seed")
        return self._observation(req.get("obs")), intent, n, rng

    def _observation(self, o: Any) -> Observation:
        cfg = self.config
        if not isinstance(o, dict):
            raise _Reject(BAD_REQUEST, f"obs must be a map, got {type(o).__name__}")
        missing = [f for f in (*self.fields, "intrinsics", "T_world_cam") if f not in o]
        if missing:
            raise _Reject(BAD_REQUEST, f"obs lacks {', '.join(missing)} ({self.spec} reads {', '.join(self.fields)})")
        rgb = o.get("rgb")
        if not isinstance(rgb, np.ndarray) or rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
            what = f"{rgb.shape} {rgb.dtype}" if isinstance(rgb, np.ndarray) else type(rgb).__name__
            raise _Reject(BAD_REQUEST, f"obs.rgb must be an (H, W, 3) uint8 array, got {what}")
        H, W = rgb.shape[:2]
        if min(H, W) < 1:
            raise _Reject(BAD_REQUEST, f"obs.rgb is empty ({H}×{W})")
        if max(H, W) > cfg.max_side:
            raise _Reject(PAYLOAD_TOO_LARGE, f"obs.rgb of {W}×{H} exceeds the server's limit of {cfg.max_side} pixels a side")
        intr = o.get("intrinsics")
        if (not isinstance(intr, list) or len(intr) != 6 or not all(isinstance(v, int | float) and not isinstance(v, bool)
                                                                   and math.isfinite(v) for v in intr)):
            raise _Reject(BAD_REQUEST, "obs.intrinsics must be [width, height, fx, fy, cx, cy] (finite numbers)")
        if (intr[0], intr[1]) != (W, H):
            raise _Reject(BAD_REQUEST, f"obs.intrinsics is {intr[0]}×{intr[1]} but obs.rgb is {W}×{H}")
        from lime_sim.geometry.camera import Intrinsics

        try:
            K = Intrinsics(int(intr[0]), int(intr[1]), float(intr[2]), float(intr[3]), float(intr[4]), float(intr[5]))
        except ValueError as e:
            raise _Reject(BAD_REQUEST, f"obs.intrinsics: {e}") from None
        T = o.get("T_world_cam")
        if not isinstance(T, np.ndarray) or T.shape != (4, 4) or T.dtype.kind != "f" or not np.all(np.isfinite(T)):
            raise _Reject(BAD_REQUEST, "obs.T_world_cam must be a finite 4×4 float array")
        depth = self._plane(o, "depth", (H, W), "iuf", np.float32, 0)
        seg = self._plane(o, "seg", (H, W), "iu", np.int32, -1)
        extras = o.get("extras", {})
        if not isinstance(extras, dict):
            raise _Reject(BAD_REQUEST, f"obs.extras must be a map, got {type(extras).__name__}")
        try:
            return Observation(rgb=rgb, depth=depth, seg=seg, intrinsics=K, T_world_cam=T, extras=extras)
        except ValueError as e:
            raise _Reject(BAD_REQUEST, f"obs: {e}") from None

    @staticmethod
    def _plane(o: dict, name: str, shape: tuple[int, int], kinds: str, dtype: Any, fill: float) -> np.ndarray:
        a = o.get(name)
        if a is None:  # not read by this policy: a shared read-only blank plane keeps Observation whole
            return _blank(shape, np.dtype(dtype).str, fill)
        if not isinstance(a, np.ndarray) or a.shape != shape or a.dtype.kind not in kinds:
            what = f"{a.shape} {a.dtype}" if isinstance(a, np.ndarray) else type(a).__name__
            raise _Reject(BAD_REQUEST, f"obs.{name} must be a {shape} array (the image's size), got {what}")
        return a

    # --------------------------------------------------------------------------------- transport
    def _process_request(self, connection: Any, request: Any) -> Any:
        """The HTTP side of the handshake: ``/healthz``, then the Origin and token checks (403 / 401)."""
        import http

        if request.path == "/healthz":
            return connection.respond(http.HTTPStatus.OK, "OK\n")
        cfg, peer = self.config, _peer(connection)
        origins = request.headers.get_all("Origin")
        if origins and (len(origins) > 1 or not cfg.origin_allowed(origins[0])):
            self.refused += 1
            log.warning("refused %s: Origin %s is not allowed", peer, ", ".join(map(repr, origins))[:200])
            return connection.respond(http.HTTPStatus.FORBIDDEN,
                                      f"Origin {origins[0][:200]!r} is not allowed: a web page may not use this policy "
                                      "server (the server's --allow-origin lists the origins that may)\n")
        if cfg.token is not None:
            auth = request.headers.get_all("Authorization")
            scheme, _, given = auth[0].strip().partition(" ") if len(auth) == 1 else ("", "", "")
            if scheme.lower() != "bearer" or not hmac.compare_digest(given.strip().encode("utf-8", "replace"),
                                                                     cfg.token.encode()):
                self.refused += 1
                log.warning("refused %s: %s token", peer, "wrong" if auth else "no")
                return connection.respond(http.HTTPStatus.UNAUTHORIZED,
                                          f"{'wrong' if auth else 'no'} token: this server needs the header "
                                          f"'Authorization: Bearer TOKEN' (the remote policy sends {TOKEN_ENV})\n")
        return None

    def _handler(self, ws: Any) -> None:
        from websockets.exceptions import ConnectionClosed

        cfg, peer = self.config, _peer(ws)
        with self._open_lock:
            admitted = self.open_connections < cfg.max_connections
            if admitted:
                self.open_connections += 1
        if not admitted:
            self.refused += 1
            log.info("refused %s: %d connections open, the limit", peer, cfg.max_connections)
            _close(ws, CLOSE_BUSY, f"server full: {cfg.max_connections} connections open (its --max-connections); "
                                   "try again later")
            return
        try:
            ws.recv_bufsize = 1 << 20  # fewer reader wake-ups for a 0.7–2.5 MB request
            _send_timeout(ws, cfg.frame_timeout_s)  # a peer that stops reading cannot block a send for ever
            ws.send(wire.pack(self.hello()))
            self._answer(ws, peer)
        except (ConnectionClosed, OSError):  # the peer went away: routine, nothing to log
            pass
        finally:
            with self._open_lock:
                self.open_connections -= 1

    def _answer(self, ws: Any, peer: str) -> None:
        """Answer requests until the peer leaves, stalls mid-request past the frame deadline or stays idle too long.

        The deadlines are checked each ``tick`` while waiting for a request, so they hold to within a tick
        (and the closing handshake's 2 s).
        """
        cfg = self.config
        tick = min(1.0, cfg.frame_timeout_s / 4, cfg.idle_timeout_s / 4)
        last = time.monotonic()  # the end of the last request (or the hello)
        started: float | None = None  # when part of the next request was first seen
        while True:
            try:
                message = ws.recv(timeout=tick)
            except TimeoutError:
                now = time.monotonic()
                if _mid_message(ws):
                    started = now if started is None else started
                    if now - started >= cfg.frame_timeout_s:
                        self.closed_stalled += 1
                        log.info("closed %s: a request incomplete after %g s", peer, cfg.frame_timeout_s)
                        _close(ws, CLOSE_STALLED, f"request incomplete after {cfg.frame_timeout_s:g} s "
                                                  "(the server's --frame-timeout)")
                        return
                else:
                    started = None
                    if now - last >= cfg.idle_timeout_s:
                        self.closed_idle += 1
                        log.info("closed %s: idle for %g s", peer, cfg.idle_timeout_s)
                        _close(ws, CLOSE_IDLE, f"idle for {cfg.idle_timeout_s:g} s (the server's --idle-timeout)")
                        return
                continue
            ws.send(self.handle(message))
            last, started = time.monotonic(), None

    def bind(self) -> PolicyServer:
        """Open the listening socket (``port`` 0: a free one; see :attr:`port`)."""
        if self._server is None:
            cfg = self.config
            self._server = _websocket_server(
                self._handler, cfg.host, cfg.port, compression=None, max_size=2 * cfg.max_bytes,
                process_request=self._process_request, open_timeout=min(10.0, cfg.frame_timeout_s),
                ping_interval=cfg.keepalive_s, ping_timeout=cfg.keepalive_s, close_timeout=2.0, logger=_WS_LOG)
        return self

    @property
    def port(self) -> int:
        if self._server is None:
            return self.config.port
        return int(self._server.socket.getsockname()[1])

    @property
    def address(self) -> str:
        host = self.config.host
        return f"[{host}]:{self.port}" if ":" in host else f"{host}:{self.port}"

    def start(self) -> PolicyServer:
        """Serve on a daemon thread; returns at once (the socket is already listening)."""
        self.bind()
        if self._thread is None:
            self._thread = threading.Thread(target=self._server.serve_forever, name=f"lime-serve-{self.port}", daemon=True)
            self._thread.start()
        return self

    def serve_forever(self) -> None:
        self.bind()
        try:
            self._server.serve_forever()
        finally:
            self.shutdown()

    def shutdown(self) -> None:
        if self._server is not None:
            self._server.shutdown()
        if self._thread is not None:
            self._thread.join(timeout=10)
            self._thread = None

    def __enter__(self) -> PolicyServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.shutdown()


@functools.lru_cache(maxsize=8)
def _blank(shape: tuple[int, int], dtype: str, fill: float) -> np.ndarray:
    a = np.full(shape, fill, dtype)
    a.setflags(write=False)
    return a


def _websocket_server(handler: Any, host: str, port: int, **kwargs: Any) -> Any:
    """websockets' threaded server, without the options an older websockets release does not know."""
    import inspect

    from websockets.sync.server import serve

    params = inspect.signature(serve).parameters
    return serve(handler, host, port, **{k: v for k, v in kwargs.items() if k in params})


def _peer(connection: Any) -> str:
    try:
        host, port = connection.remote_address[:2]
        return f"[{host}]:{port}" if ":" in str(host) else f"{host}:{port}"
    except Exception:  # a socket already gone
        return "a client"


def _close(ws: Any, code: int, reason: str) -> None:
    """Close ``ws`` with ``code`` and ``reason`` (at most 123 bytes, the close frame's room); a vanished peer is fine."""
    from websockets.exceptions import ConnectionClosed

    try:
        ws.close(code, reason.encode()[:123].decode("utf-8", "ignore"))
    except (ConnectionClosed, OSError):
        pass


def _send_timeout(ws: Any, seconds: float) -> None:
    """Bound every send on ``ws``'s socket by ``seconds`` (SO_SNDTIMEO: no watchdog thread, no per-send cost)."""
    import socket
    import struct

    sec = int(seconds)
    try:
        ws.socket.setsockopt(socket.SOL_SOCKET, socket.SO_SNDTIMEO, struct.pack("ll", sec, int((seconds - sec) * 1e6)))
    except (OSError, AttributeError, struct.error):  # platforms without it keep the blocking send
        pass


def _mid_message(ws: Any) -> bool:
    """Part of a request has arrived: bytes of an unfinished frame, or the first frames of a fragmented message.

    Read from websockets' protocol state (its stream reader's buffer; the size of the message being received,
    None between messages, ``current_size`` since websockets 14, ``cur_size`` before); where a release lacks them
    this says False, and only the idle timeout applies.
    """
    protocol = getattr(ws, "protocol", None)
    size = getattr(protocol, "current_size", getattr(protocol, "cur_size", None))
    return size is not None or bool(getattr(getattr(protocol, "reader", None), "buffer", b""))


def _routine(exc: BaseException | None) -> bool:
    """A peer that left, reset, stopped answering pings or broke off its handshake: nothing to debug."""
    from websockets.exceptions import ConnectionClosed, InvalidHandshake

    seen = 0
    while exc is not None and seen < 8:
        if isinstance(exc, ConnectionClosed | InvalidHandshake | OSError | EOFError):
            return True
        exc, seen = exc.__cause__ or exc.__context__, seen + 1
    return False


class _QuietRoutine(logging.Filter):
    """websockets logs a keepalive timeout or a reset peer as an error with a traceback: make it one INFO line."""

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        if exc is None or not _routine(exc):
            return True
        record.msg, record.args = f"{record.getMessage()}: {type(exc).__name__}: {exc}", None
        record.exc_info, record.exc_text = None, None
        record.levelno, record.levelname = logging.INFO, "INFO"
        return _WS_LOG.isEnabledFor(logging.INFO)


_WS_LOG = logging.getLogger("lime_sim.serve.websockets")
_WS_LOG.addFilter(_QuietRoutine())


# ------------------------------------------------------------------------------- subprocess
#: The line ``lime-sim serve`` prints once it listens (tests and ``perf serve`` wait for it).
READY = "lime-sim serve: listening on ws://"


class ServerProcess:
    """A ``lime-sim serve`` child process (from :func:`spawn_server`); a context manager that kills it."""

    def __init__(self, proc: subprocess.Popen, address: str) -> None:
        self.proc, self.address = proc, address

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)

    def __enter__(self) -> ServerProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.kill()


def spawn_server(spec: str, host: str = "127.0.0.1", args: tuple[str, ...] = (), timeout_s: float = 120.0,
                 env: dict[str, str] | None = None) -> ServerProcess:
    """Start ``lime-sim serve --policy SPEC --port 0`` in a child process and wait until it listens."""
    import queue

    cmd = [sys.executable, "-m", "lime_sim.cli.main", "serve", "--policy", spec, "--host", host, "--port", "0", *args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env={**os.environ, **(env or {})})
    lines: queue.Queue[str] = queue.Queue()

    def drain() -> None:  # reads stdout to its end, so the child never blocks on a full pipe
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.put(line)

    threading.Thread(target=drain, daemon=True).start()
    deadline = time.monotonic() + timeout_s
    while True:
        left = deadline - time.monotonic()
        try:
            line = lines.get(timeout=max(0.01, min(left, 0.5)))
        except queue.Empty:
            line = ""
        if line.startswith(READY):
            return ServerProcess(proc, line[len(READY):].split()[0].rstrip("/"))
        if left <= 0 or (not line and proc.poll() is not None):
            proc.kill()
            proc.wait()
            raise RuntimeError(f"`{' '.join(cmd)}` did not start listening within {timeout_s:g} s "
                               f"(exit status {proc.returncode})")
