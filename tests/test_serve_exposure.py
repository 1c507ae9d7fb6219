"""The policy server facing untrusted peers: frame deadline, idle timeout, connection cap, Origin check, token,
malformed fields (400, never 500 nor a crash), quiet logs, and a load of well-formed clients among stallers and
garbage senders.

Loopback only; the cheap ``random`` policy throughout. Stallers and handshakes are written by hand on raw sockets,
so the server sees exactly the bytes a hostile client would send.
"""

from __future__ import annotations

import base64
import logging
import os
import socket
import struct
import threading
import time

import numpy as np
import pytest

pytest.importorskip("websockets")
pytest.importorskip("msgpack")

from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import camera_pose
from lime_sim.observation import Observation
from lime_sim.policy import make_policy
from lime_sim.serve import wire
from lime_sim.serve.client import PolicyClient, RemotePolicyError, encode_observation
from lime_sim.serve.server import PolicyServer, ServeConfig, is_loopback, spawn_server

INTENT = "look under the table"
TOKEN = "k3y-for-the-tests_0123456789"


def observation(h: int = 36, w: int = 64, seed: int = 0) -> Observation:
    rng = np.random.default_rng(seed)
    return Observation(rgb=rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8),
                       depth=rng.uniform(0.3, 5.0, size=(h, w)).astype(np.float32),
                       seg=rng.integers(-1, 5, size=(h, w)).astype(np.int32),
                       intrinsics=Intrinsics.from_focal(w, h, 0.5 * w),
                       T_world_cam=camera_pose([0.5, -0.2, 1.5], np.deg2rad(30.0)),
                       extras={"target": {"center": np.array([3.0, 1.0, 0.8]), "standoff_m": 0.8, "instance_id": 2}})


def request(**kw) -> dict:
    return {"type": "propose", "obs": encode_observation(observation(), ["rgb", "depth", "seg", "extras"]),
            "intent": INTENT, "n": 2, "rng": wire.rng_state(np.random.default_rng(0)), **kw}


@pytest.fixture(autouse=True)
def _no_token_in_the_environment(monkeypatch):
    monkeypatch.delenv("LIME_SIM_SERVE_TOKEN", raising=False)


# ------------------------------------------------------------------------------- raw websocket peers
def handshake(address: str, headers: tuple[str, ...] = ()) -> tuple[socket.socket, bytes, bytes]:
    """A websocket opening handshake by hand: (socket, the response's status line and headers, bytes after them)."""
    host, port = address.rsplit(":", 1)
    s = socket.create_connection((host, int(port)), timeout=10)
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall((f"GET / HTTP/1.1\r\nHost: {address}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
               + "".join(f"{h}\r\n" for h in headers) + "\r\n").encode())
    buf = b""
    while b"\r\n\r\n" not in buf:
        chunk = s.recv(65536)
        if not chunk:
            break
        buf += chunk
    head, _, rest = buf.partition(b"\r\n\r\n")
    return s, head, rest


def frame_header(length: int, fin: bool = True) -> bytes:
    """A client's binary frame header for ``length`` payload bytes, masked with a zero key (payload sent as is)."""
    first = (0x80 if fin else 0) | 0x2
    if length < 126:
        size = bytes([0x80 | length])
    elif length < 65536:
        size = bytes([0x80 | 126]) + struct.pack(">H", length)
    else:
        size = bytes([0x80 | 127]) + struct.pack(">Q", length)
    return bytes([first]) + size + b"\x00\x00\x00\x00"


def wait_for_close(s: socket.socket, buf: bytes, timeout_s: float) -> tuple[int | None, str, float]:
    """Read the server's frames until its close frame: (close code, reason, seconds waited); (None, "", t) if none came."""
    t0 = time.perf_counter()
    s.settimeout(0.05)
    while time.perf_counter() - t0 < timeout_s:
        while len(buf) >= 2:  # server frames are unmasked
            n, off = buf[1] & 0x7F, 2
            if n == 126:
                n, off = struct.unpack(">H", buf[2:4])[0], 4
            elif n == 127:
                n, off = struct.unpack(">Q", buf[2:10])[0], 10
            if len(buf) < off + n:
                break
            op, payload, buf = buf[0] & 0x0F, buf[off:off + n], buf[off + n:]
            if op == 0x8:
                code = struct.unpack(">H", payload[:2])[0] if len(payload) >= 2 else None
                return code, payload[2:].decode("utf-8", "replace"), time.perf_counter() - t0
        try:
            chunk = s.recv(65536)
        except TimeoutError:
            continue
        if not chunk:
            return None, "", time.perf_counter() - t0
        buf += chunk
    return None, "", time.perf_counter() - t0


# ------------------------------------------------------------------------------------ frame deadline
def _partial_frame(s: socket.socket) -> None:
    s.sendall(frame_header(1 << 20) + b"\x00" * (256 << 10))  # a quarter of a 1 MiB request, then nothing


def _first_fragment(s: socket.socket) -> None:
    s.sendall(frame_header(1000, fin=False) + b"\x00" * 1000)  # a complete first fragment, never the rest


def _trickle(s: socket.socket) -> None:
    def drip() -> None:  # a byte every 50 ms: every read succeeds, the request never completes
        try:
            s.sendall(frame_header(1 << 20))
            while True:
                s.sendall(b"\x00")
                time.sleep(0.05)
        except OSError:
            pass

    threading.Thread(target=drip, daemon=True).start()


@pytest.mark.parametrize("stall", [_partial_frame, _first_fragment, _trickle], ids=["partial", "fragment", "trickle"])
def test_a_stalled_request_is_closed_within_the_frame_deadline(stall):
    cfg = ServeConfig(port=0, frame_timeout_s=0.5)
    with PolicyServer.from_spec("random", cfg) as srv:
        idle = PolicyClient(srv.address)  # connected and silent: no request has begun, the deadline does not apply
        before = idle._ws
        s, head, rest = handshake(srv.address)
        assert head.startswith(b"HTTP/1.1 101"), head
        stall(s)
        code, reason, waited = wait_for_close(s, rest, 10.0)
        s.close()
        assert code == 1008 and "incomplete" in reason, (code, reason)
        assert 0.45 <= waited <= 0.5 + 2.0, waited  # the deadline, plus a tick and a loaded machine's slack
        assert srv.closed_stalled == 1
        time.sleep(0.6)
        assert idle.propose(observation(), INTENT, 2, np.random.default_rng(0)).n == 2
        assert idle._ws is before and srv.closed_idle == 0  # the same connection: it was never closed
        idle.close()


def test_an_idle_connection_is_closed_and_the_remote_policy_reconnects_by_itself():
    with PolicyServer.from_spec("random", ServeConfig(port=0, idle_timeout_s=0.4)) as srv:
        remote, local = make_policy(f"remote@{srv.address}"), make_policy("random")
        ra, la = np.random.default_rng(3), np.random.default_rng(3)
        np.testing.assert_array_equal(remote.propose(observation(), INTENT, 2, ra).T_cam_target,
                                      local.propose(observation(), INTENT, 2, la).T_cam_target)
        deadline = time.monotonic() + 10
        while srv.closed_idle == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert srv.closed_idle == 1
        np.testing.assert_array_equal(remote.propose(observation(), INTENT, 2, ra).T_cam_target,
                                      local.propose(observation(), INTENT, 2, la).T_cam_target)


# ----------------------------------------------------------------------------------- connection cap
def test_the_connection_cap_refuses_extra_connections_with_a_clear_reason():
    with PolicyServer.from_spec("random", ServeConfig(port=0, max_connections=2)) as srv:
        a, b = PolicyClient(srv.address), PolicyClient(srv.address)
        with pytest.raises(RemotePolicyError, match=r"server full: 2 connections open.*--max-connections") as e:
            PolicyClient(srv.address)
        assert e.value.code == 503
        s, _, rest = handshake(srv.address)  # what any websocket client sees: close code 1013 and the reason
        code, reason, _ = wait_for_close(s, rest, 10.0)
        s.close()
        assert code == 1013 and "server full" in reason
        assert a.propose(observation(), INTENT, 2, seed=1).n == 2  # the admitted ones are served as before
        a.close()
        deadline = time.monotonic() + 10
        while True:  # a freed place is taken by the next client
            try:
                c = PolicyClient(srv.address)
                break
            except RemotePolicyError:
                assert time.monotonic() < deadline, "a closed connection's place was never freed"
                time.sleep(0.05)
        assert c.propose(observation(), INTENT, 2, seed=1).n == 2
        assert srv.open_connections == 2 and srv.refused >= 2
        b.close()
        c.close()


# ------------------------------------------------------------------------------------- Origin, token
def _status(address: str, *headers: str) -> int:
    s, head, _ = handshake(address, headers)
    s.close()
    return int(head.split()[1])


def test_origin_headers_are_refused_unless_allowed():
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    with PolicyServer.from_spec("random", ServeConfig(port=0)) as srv:
        with pytest.raises(InvalidStatus) as e:  # a web page's websocket: the browser always sends its Origin
            connect(f"ws://{srv.address}", origin="http://evil.example", open_timeout=5)
        assert e.value.response.status_code == 403 and b"not allowed" in e.value.response.body
        assert _status(srv.address, "Origin: null") == 403  # a sandboxed page or a file://
        assert _status(srv.address) == 101  # native clients send none
        assert PolicyClient(srv.address).propose(observation(), INTENT, 2, seed=0).n == 2
    cfg = ServeConfig(port=0, allow_origins=("http://localhost:3000, https://App.example/", "http://127.0.0.1:8000"))
    assert cfg.allow_origins == ("http://localhost:3000", "https://app.example", "http://127.0.0.1:8000")
    with PolicyServer.from_spec("random", cfg) as srv:
        for origin in ("http://localhost:3000", "https://app.example", "http://127.0.0.1:8000"):
            with connect(f"ws://{srv.address}", origin=origin, open_timeout=5) as ws:
                assert wire.unpack(ws.recv(timeout=5))["type"] == "hello"
        for origin in ("http://localhost:3001", "https://app.example.evil.com", "http://evil.example"):
            assert _status(srv.address, f"Origin: {origin}") == 403, origin
        assert _status(srv.address, "Origin: http://localhost:3000", "Origin: http://evil.example") == 403
    with PolicyServer.from_spec("random", ServeConfig(port=0, allow_origins=("*",))) as srv:
        assert _status(srv.address, "Origin: http://anything.example") == 101


def test_a_token_is_required_and_checked(monkeypatch):
    with PolicyServer.from_spec("random", ServeConfig(port=0, token=TOKEN)) as srv:
        with pytest.raises(RemotePolicyError, match=r"wants a token.*LIME_SIM_SERVE_TOKEN.*\(no token: ") as e:
            PolicyClient(srv.address)
        assert e.value.code == 401
        with pytest.raises(RemotePolicyError, match=r"not the server's \(wrong token: ") as e:
            PolicyClient(srv.address, token=TOKEN + "x")
        assert e.value.code == 401
        assert _status(srv.address, f"Authorization: Bearer {TOKEN[:-1]}") == 401
        assert _status(srv.address, f"Authorization: Bearer {TOKEN}", f"Authorization: Bearer {TOKEN}") == 401
        assert _status(srv.address, f"Authorization: Bearer {TOKEN}", "Origin: http://evil.example") == 403
        c = PolicyClient(srv.address, token=TOKEN)
        assert c.hello["limits"]["token_required"] is True and TOKEN not in repr(c.hello)
        assert c.propose(observation(), INTENT, 2, seed=0).n == 2
        c.close()
        # the remote policy: the token field, or the environment variable (the usual remote@HOST:PORT spec)
        remote = make_policy(f"remote@{srv.address}", token=TOKEN)
        assert remote.propose(observation(), INTENT, 2, np.random.default_rng(0)).n == 2
        assert TOKEN not in repr(remote.config)
        monkeypatch.setenv("LIME_SIM_SERVE_TOKEN", TOKEN)
        remote = make_policy(f"remote@{srv.address}", timeout_s=30.0)
        assert remote.propose(observation(), INTENT, 2, np.random.default_rng(0)).n == 2
        assert srv.refused == 5
    with PolicyServer.from_spec("random", ServeConfig(port=0)) as srv:  # a token sent to a server without one: fine
        assert PolicyClient(srv.address, token=TOKEN).propose(observation(), INTENT, 2, seed=0).n == 2


def test_listening_beyond_loopback_needs_a_token():
    from typer.testing import CliRunner

    from lime_sim.cli.main import app

    for host in ("127.0.0.1", "127.0.0.9", "localhost", "::1", "[::1]"):
        assert is_loopback(host)
        ServeConfig(host=host)
    for host in ("0.0.0.0", "", "::", "192.168.1.20", "example.com"):
        assert not is_loopback(host)
        with pytest.raises(ValueError, match="needs a token"):
            ServeConfig(host=host)
        assert ServeConfig(host=host, token=TOKEN).token == TOKEN
    for bad in ("", "has space", "tab\there", "ünïcode", "x" * 2000):
        with pytest.raises(ValueError, match="visible ASCII"):
            ServeConfig(token=bad)
    r = CliRunner().invoke(app, ["serve", "--policy", "random", "--host", "0.0.0.0", "--port", "0"],
                           env={"LIME_SIM_SERVE_TOKEN": None})
    assert r.exit_code == 2 and "needs a token" in r.output and "LIME_SIM_SERVE_TOKEN" in r.output, r.output
    r = CliRunner().invoke(app, ["serve", "--policy", "random", "--port", "0", "--token", "two words"])
    assert r.exit_code == 2 and "visible ASCII" in r.output, r.output
    # the options explain themselves
    r = CliRunner().invoke(app, ["serve", "--help"], terminal_width=200)
    text = " ".join(r.output.split())
    for words in ("--max-connections", "--frame-timeout", "--idle-timeout", "--allow-origin", "--token",
                  "LIME_SIM_SERVE_TOKEN", "Origin header", "code 1013", "code 1008", "loopback"):
        assert words in text, words


# --------------------------------------------------------------------------------------- bad fields
BAD_RNG_STATES = {
    "unhashable generator name": {"bit_generator": ["PCG64"], "state": {}},
    "generator name a map": {"bit_generator": {"x": 1}},
    "MT19937 pos far past its key": {"bit_generator": "MT19937", "state": {"key": np.zeros(624, np.uint32), "pos": 10**5}},
    "MT19937 pos negative": {"bit_generator": "MT19937", "state": {"key": np.zeros(624, np.uint32), "pos": -5}},
    "MT19937 key float": {"bit_generator": "MT19937", "state": {"key": np.zeros(624), "pos": 0}},
    "MT19937 key short": {"bit_generator": "MT19937", "state": {"key": np.zeros(10, np.uint32), "pos": 0}},
    "Philox buffer_pos far out": {**np.random.Philox(0).state, "buffer_pos": 10**6},
    "PCG64 has_uint32 7": {**np.random.PCG64(0).state, "has_uint32": 7},
    "PCG64 uinteger negative": {**np.random.PCG64(0).state, "uinteger": -1},
    "PCG64 word too big": {**np.random.PCG64(0).state, "state": {"state": 2**200, "inc": 1}},
    "PCG64 word a string": {**np.random.PCG64(0).state, "state": {"state": "12", "inc": 1}},
    "PCG64 without inc": {**np.random.PCG64(0).state, "state": {"state": 1}},
    "PCG64 extra key": {**np.random.PCG64(0).state, "evil": 1},
    "state a list": {"bit_generator": "SFC64", "state": [1, 2]},
    "rng a string": "PCG64",
    "rng none": None,
}


def test_malformed_rng_states_get_400_and_never_crash_the_server():
    """In a child process: before the check, an MT19937 ``pos`` past its key crashed the server (numpy reads out of bounds)."""
    from websockets.sync.client import connect

    with spawn_server("random", env={"OMP_NUM_THREADS": "1"}) as proc:
        with connect(f"ws://{proc.address}", compression=None, max_size=None, open_timeout=10) as ws:
            ws.recv(timeout=10)
            for what, state in BAD_RNG_STATES.items():
                ws.send(wire.pack(request(rng=state)))
                reply = wire.unpack(ws.recv(timeout=10))
                assert reply.get("error", {}).get("code") == 400, (what, reply)
                assert "rng" in reply["error"]["message"], (what, reply)
            for bg in ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64"):  # every valid state is still accepted
                rng = np.random.Generator(getattr(np.random, bg)(7))
                rng.random(3)
                ws.send(wire.pack(request(rng=wire.rng_state(rng))))
                assert wire.unpack(ws.recv(timeout=10))["proposal"]["T_cam_target"].shape == (2, 4, 4), bg
        assert proc.proc.poll() is None


@pytest.mark.parametrize("intent", ["look\nunder the table", "tab\tthere", "nul\x00byte", "esc\x1b[31m red",
                                    "del\x7f", "rtl \u202eelbat", "isolate \u2066x\u2069", "c1 \x85 next line"])
def test_control_characters_in_an_intent_get_400_like_the_cli_refuses_them(intent):
    from lime_sim.tasks.components import check_intent_text

    with pytest.raises(ValueError, match="control character") as cli:  # the CLI's check
        check_intent_text(intent)
    srv = PolicyServer.from_spec("random", ServeConfig(port=0))
    reply = wire.unpack(srv.handle(wire.pack(request(intent=intent))))
    assert reply["error"] == {"code": 400, "message": str(cli.value)}
    assert "proposal" in wire.unpack(srv.handle(wire.pack(request(intent="look under the table, then left"))))


def test_every_malformed_field_gets_a_4xx_never_a_500():
    """Each field of a valid request replaced by values of the wrong type, size or range (and removed)."""
    import msgpack

    srv = PolicyServer.from_spec("oracle", ServeConfig(port=0))
    good = msgpack.unpackb(wire.pack(request(id=3)), raw=False)  # plain builtins: arrays as their marker maps
    bad_values = [None, True, -1, 2**64 - 1, 1.5, float("nan"), "", "x", "a\x00b", [], [1, 2], {}, {"a": 1}, b"\x00",
                  wire.to_wire(np.zeros(3)), wire.to_wire(np.zeros((4, 4), np.float32)), {"__int__": "9" * 70}]

    def paths(d, pre=()):
        for k, v in (d.items() if isinstance(d, dict) else enumerate(d)):
            yield (*pre, k)
            if isinstance(v, dict | list) and not (isinstance(v, dict) and "__nd__" in v):
                yield from paths(v, (*pre, k))

    def edited(p, value, remove=False):
        req = msgpack.unpackb(msgpack.packb(good, use_bin_type=True), raw=False)
        x = req
        for k in p[:-1]:
            x = x[k]
        if remove:
            del x[p[-1]]
        else:
            x[p[-1]] = value
        return msgpack.packb(req, use_bin_type=True)

    codes: dict[int, int] = {}
    for p in paths(good):
        for data in [edited(p, v) for v in bad_values] + ([edited(p, None, True)] if isinstance(p[-1], str) else []):
            reply = wire.unpack(srv.handle(data))
            code = reply.get("error", {}).get("code", 200)
            codes[code] = codes.get(code, 0) + 1
            assert code < 500, (p, reply)
    assert codes.get(400, 0) > 300 and srv.errors > 300


# ------------------------------------------------------------------------------------------- logs
def test_keepalive_timeouts_and_resets_are_logged_as_one_line_without_a_traceback(caplog):
    from websockets.exceptions import ConnectionClosedError
    from websockets.frames import Close

    from lime_sim.serve.server import _WS_LOG

    caplog.set_level(logging.INFO, logger="lime_sim.serve")
    cfg = ServeConfig(port=0, keepalive_s=0.2)
    with PolicyServer.from_spec("random", cfg) as srv:
        silent, _, rest = handshake(srv.address)  # never reads, never answers a ping
        reset, _, _ = handshake(srv.address)
        reset.sendall(frame_header(1000) + b"\x00" * 10)
        reset.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        reset.close()  # RST mid-frame
        code, _, _ = wait_for_close(silent, rest, 10.0)
        assert code == 1011  # "keepalive ping timeout"
        time.sleep(3.0)  # the closing handshake's time-out, after which websockets logs the keepalive failure
        silent.close()
        deadline = time.monotonic() + 10
        while srv.open_connections and time.monotonic() < deadline:
            time.sleep(0.05)
        assert srv.open_connections == 0
    # what websockets logs for those, and what the server leaves of it
    _WS_LOG.error("keepalive ping failed", exc_info=ConnectionClosedError(Close(1011, "keepalive ping timeout"), None))
    _WS_LOG.error("parser failed", exc_info=ValueError("a bug"))  # not routine: its traceback stays
    ws_records = [r for r in caplog.records if r.name == _WS_LOG.name]
    quiet = [r for r in ws_records if "keepalive" in r.getMessage()]
    assert quiet and all(r.levelno == logging.INFO and r.exc_info is None for r in quiet)
    assert [r.getMessage() for r in caplog.records if r.exc_info] == ["parser failed"]


# ------------------------------------------------------------------------------------------- load
def _rss_mb(pid: int) -> float | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            return next(int(line.split()[1]) / 1024 for line in f if line.startswith("VmRSS:"))
    except (OSError, StopIteration):
        return None


@pytest.mark.parametrize("per_client", [30, pytest.param(200, marks=pytest.mark.slow)])
def test_load_well_formed_clients_among_stallers_and_garbage_senders(per_client, capfd):
    """50 clients × ``per_client`` requests, each answer checked against a local call, while 10 clients keep starting
    requests and stalling and 10 keep sending garbage (half raw TCP, half websocket messages). Every staller is closed
    by the frame deadline, the server's memory stays bounded, and its log holds no traceback."""
    from websockets.sync.client import connect

    clients, stallers, garbage, frame_timeout = 50, 10, 10, 1.0
    args = ("--max-connections", "100", "--frame-timeout", str(frame_timeout), "--max-mb", "4")
    obs, local = observation(), make_policy("random")
    with spawn_server("random", args=args, env={"OMP_NUM_THREADS": "1"}) as proc:
        pid, running, lock = proc.proc.pid, threading.Event(), threading.Lock()
        host, port = proc.address.rsplit(":", 1)
        errors: list[str] = []
        answered, closed_stalls, garbage_rounds, rss = [0], [], [0], []

        def fail(what: str) -> None:
            with lock:
                errors.append(what)

        def client(k: int) -> None:
            try:
                c = PolicyClient(proc.address, timeout_s=60.0)
                rr, lr = np.random.default_rng(k), np.random.default_rng(k)
                for _ in range(per_client):
                    a, b = c.propose(obs, INTENT, 3, rr), local.propose(obs, INTENT, 3, lr)
                    if not np.array_equal(a.T_cam_target, b.T_cam_target) or repr(rr.bit_generator.state) != repr(lr.bit_generator.state):
                        fail(f"client {k}: a wrong answer")
                        return
                    with lock:
                        answered[0] += 1
                c.close()
            except Exception as e:
                fail(f"client {k}: {e!r}")

        def staller(k: int) -> None:
            try:
                while running.is_set():
                    s, _, rest = handshake(proc.address)
                    s.sendall(frame_header(2 << 20) + b"\x00" * (1 << 20))  # 1 of 2 MiB, then silence
                    code, _, waited = wait_for_close(s, rest, frame_timeout + 10.0)
                    s.close()
                    if code != 1008:
                        fail(f"staller {k}: not closed by the frame deadline (close code {code}, {waited:.1f} s)")
                        return
                    with lock:
                        closed_stalls.append(waited)
            except Exception as e:
                fail(f"staller {k}: {e!r}")

        def garbler(k: int) -> None:
            rng = np.random.default_rng(100 + k)
            try:
                while running.is_set():
                    if k % 2:  # not even HTTP
                        with socket.create_connection((host, int(port)), timeout=15) as s:
                            s.sendall(rng.bytes(int(rng.integers(1, 2000))) + b"\r\n\r\n")
                            while s.recv(65536):
                                pass
                    else:  # websocket messages that are not requests
                        with connect(f"ws://{proc.address}", open_timeout=15, max_size=None) as ws:
                            ws.recv(timeout=15)
                            for data in (rng.bytes(int(rng.integers(0, 5000))), "text", wire.pack({"n": "x"})[:-1]):
                                ws.send(data)
                                if wire.unpack(ws.recv(timeout=30))["error"]["code"] not in (400, 415):
                                    fail(f"garbage sender {k}: not a 4xx")
                                    return
                    with lock:
                        garbage_rounds[0] += 1
                    time.sleep(0.25)  # a steady drizzle, not a flood that only measures the machine
            except Exception as e:
                fail(f"garbage sender {k}: {e!r}")

        def sample() -> None:
            while running.is_set():
                rss.append(_rss_mb(pid))
                time.sleep(0.1)

        warm = PolicyClient(proc.address)
        for _ in range(20):
            warm.propose(obs, INTENT, 3, seed=0)
        warm.close()
        base = _rss_mb(pid)
        running.set()
        side = [threading.Thread(target=f, args=(k,), daemon=True)
                for f, n in ((staller, stallers), (garbler, garbage)) for k in range(n)]
        side.append(threading.Thread(target=sample, daemon=True))
        main = [threading.Thread(target=client, args=(k,), daemon=True) for k in range(clients)]
        t0 = time.perf_counter()
        for t in side + main:
            t.start()
        for t in main:
            t.join(600)
        wall = time.perf_counter() - t0
        time.sleep(frame_timeout + 1.5)  # every staller sees out at least one deadline
        running.clear()
        for t in side:
            t.join(30)
        alive = proc.proc.poll() is None
    peak = max((r for r in rss if r is not None), default=None)
    err = capfd.readouterr().err
    with capfd.disabled():
            print(f"\nload: {clients} clients × {per_client} requests in {wall:.1f} s with {stallers} stallers "
                  f"({len(closed_stalls)} stalls closed after {np.median(closed_stalls or [0]):.2f} s median) and "
                  f"{garbage} garbage senders ({garbage_rounds[0]} rounds); server RSS {base or 0:.0f} → peak {peak or 0:.0f} MB")
    assert errors == [] and alive
    assert answered[0] == clients * per_client
    assert len(closed_stalls) >= stallers and max(closed_stalls) < frame_timeout + 4.0
    assert garbage_rounds[0] >= garbage
    if base is not None and peak is not None:
        assert peak - base < 150, (base, peak)  # 10 half-sent requests at a time, not an ever-growing pile
    assert "Traceback" not in err and "failed" not in err, err[-3000:]
