"""The policy server and the ``remote`` policy: wire format, bit-equal results, load, fuzz, time-outs, a killed server.

Loopback only. Cheap baselines for most tests; the shipped LIME checkpoint for one local-vs-remote equality.
"""

from __future__ import annotations

import dataclasses
import socket
import threading
import time
from typing import ClassVar

import numpy as np
import pytest

pytest.importorskip("websockets")
pytest.importorskip("msgpack")

from lime_sim.geometry.camera import Intrinsics
from lime_sim.geometry.se3 import camera_pose
from lime_sim.observation import Observation
from lime_sim.policy import POLICIES, make_policy, policy_names
from lime_sim.policy.base import parse_policy_spec
from lime_sim.registry import RegistryError
from lime_sim.serve import wire
from lime_sim.serve.client import PolicyClient, RemotePolicyError, encode_observation
from lime_sim.serve.server import PolicyServer, ServeConfig, spawn_server

H, W = 72, 128
INTENT = "look under the table"


def observation(h: int = H, w: int = W, seed: int = 0) -> Observation:
    rng = np.random.default_rng(seed)
    return Observation(
        rgb=rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8),
        depth=rng.uniform(0.3, 5.0, size=(h, w)).astype(np.float32),
        seg=rng.integers(-1, 5, size=(h, w)).astype(np.int32),
        intrinsics=Intrinsics.from_focal(w, h, 0.5 * w),
        T_world_cam=camera_pose([0.5, -0.2, 1.5], np.deg2rad(30.0)),
        extras={"target": {"center": np.array([3.0, 1.0, 0.8]), "standoff_m": 0.8, "name": "sofa", "id": 2,
                           "instance_id": 2, "size": np.float64(1.2)}},
    )


@pytest.fixture(scope="module")
def servers():
    """One in-thread server per cheap policy, on free loopback ports."""
    out = {name: PolicyServer.from_spec(name, ServeConfig(port=0, max_bytes=2**20)).start()
           for name in ("random", "explorer", "oracle", "visible_oracle")}
    yield out
    for s in out.values():
        s.shutdown()


def same(a, b) -> None:
    """Two proposals are equal bit for bit (timings and the client's round-trip note aside)."""
    np.testing.assert_array_equal(a.T_cam_target, b.T_cam_target)
    assert a.T_cam_target.dtype == b.T_cam_target.dtype == np.float64
    assert (a.gain_text, a.stop) == (b.gain_text, b.stop)
    ia = {k: v for k, v in a.info.items() if k != "remote"}
    ib = {k: v for k, v in b.info.items() if k != "remote"}
    assert wire.pack(ia) == wire.pack(ib)


# ------------------------------------------------------------------------------------------ wire
def test_wire_round_trips_arrays_scalars_and_big_ints():
    msg = {"u8": np.arange(24, dtype=np.uint8).reshape(2, 3, 4), "f4": np.linspace(0, 1, 7, dtype=np.float32),
           "f8": np.eye(4)[None].repeat(3, 0), "i4": np.array([[-1, 2]], np.int32), "b": np.array([True, False]),
           "empty": np.zeros((0, 3)), "be": np.arange(3, dtype=">i8"), "scalar": np.float32(1.5), "big": 2**127 + 5,
           "neg": -(2**100), "nested": [{"x": (1, 2.5, None, "s")}], "bytes": b"\x00\x01"}
    out = wire.unpack(wire.pack(msg))
    for k in ("u8", "f4", "f8", "i4", "b", "empty"):
        assert out[k].dtype == msg[k].dtype and out[k].shape == msg[k].shape
        np.testing.assert_array_equal(out[k], msg[k])
        assert out[k].flags.writeable
    np.testing.assert_array_equal(out["be"], [0, 1, 2])
    assert out["scalar"] == np.float32(1.5) and out["scalar"].dtype == np.float32
    assert out["big"] == 2**127 + 5 and out["neg"] == -(2**100)
    assert out["nested"] == [{"x": [1, 2.5, None, "s"]}] and out["bytes"] == b"\x00\x01"
    for bad in (np.array(["a"]), np.array([object()]), {1: 2}, {"s": {1, 2}}, np.zeros(2, complex)):
        with pytest.raises(TypeError):
            wire.pack(bad)


@pytest.mark.parametrize("bad", [
    {"__nd__": 1, "dtype": "<f8", "shape": [2], "data": b"\x00" * 15},  # length mismatch
    {"__nd__": 1, "dtype": "|O", "shape": [1], "data": b"\x00" * 8},  # object dtype
    {"__nd__": 1, "dtype": "V8", "shape": [1], "data": b"\x00" * 8},
    {"__nd__": 1, "dtype": "(2,)f8", "shape": [1], "data": b"\x00" * 16},
    {"__nd__": 1, "dtype": "<f8", "shape": [-1], "data": b""},
    {"__nd__": 1, "dtype": "<f8", "shape": "2", "data": b"\x00" * 16},
    {"__nd__": 1, "dtype": 5, "shape": [1], "data": b"\x00" * 8},
    {"__int__": "12a"},
])
def test_wire_rejects_bad_markers(bad):
    import msgpack

    with pytest.raises(wire.WireError):
        wire.unpack(msgpack.packb({"x": bad}))


@pytest.mark.parametrize("bg", ["PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64"])
def test_rng_state_travels_exactly(bg):
    rng = np.random.Generator(getattr(np.random, bg)(123))
    rng.random(3)
    rng.integers(0, 10, size=1, dtype=np.uint32)  # leaves a buffered half word in some bit generators
    copy = wire.generator_from_state(wire.unpack(wire.pack(wire.rng_state(rng))))
    assert copy.bit_generator.state.__repr__() == rng.bit_generator.state.__repr__()
    np.testing.assert_array_equal(copy.random(5), rng.random(5))
    with pytest.raises(wire.WireError):
        wire.generator_from_state({"bit_generator": "os.system", "state": {}})
    with pytest.raises(wire.WireError):
        wire.generator_from_state({"bit_generator": bg, "state": "nope"})


# ------------------------------------------------------------------------------------------ specs
def test_policy_specs_and_the_remote_registration():
    assert parse_policy_spec("lime@/some/ckpt") == ("lime", {"checkpoint": "/some/ckpt"})
    assert parse_policy_spec("remote@127.0.0.1:9") == ("remote", {"address": "127.0.0.1:9"})
    assert parse_policy_spec("random") == ("random", {})
    with pytest.raises(RegistryError, match=r"takes no @ARG.*only lime takes"):
        parse_policy_spec("random@x")
    with pytest.raises(RegistryError, match="empty HOST:PORT"):
        parse_policy_spec("remote@")
    with pytest.raises(RegistryError, match="did you mean 'remote'"):
        POLICIES.get("remot@1.2.3.4:5")
    assert POLICIES.get("remote@h:1").__name__ == "RemotePolicyConfig"
    # it needs a server: not among the every-policy names, but registered and listed on request
    assert "remote" not in policy_names() and "remote" in policy_names(include_remote=True)
    with pytest.raises(ValueError, match="HOST:PORT"):
        make_policy("remote@localhost")
    with pytest.raises(TypeError, match="disagree"):
        make_policy("remote@h:1", address="h:2")


# --------------------------------------------------------------------------------------- equality
@pytest.mark.parametrize("name", ["random", "explorer", "oracle", "visible_oracle"])
def test_remote_equals_local_bit_for_bit_and_the_rng_stream_too(servers, name):
    srv = servers[name]
    remote, local = make_policy(f"remote@{srv.address}"), make_policy(name)
    assert (remote.name, remote.privileged) == (name, bool(getattr(POLICIES.get(name), "privileged", False)))
    obs = observation()
    ra, la = np.random.default_rng(42), np.random.default_rng(42)
    for n in (1, 5, 3):
        same(remote.propose(obs, INTENT, n, ra), local.propose(obs, INTENT, n, la))
        assert repr(ra.bit_generator.state) == repr(la.bit_generator.state)
    np.testing.assert_array_equal(ra.random(4), la.random(4))  # the stream continues identically
    # a seed instead of a generator: the server's default_rng(seed), as a local caller's
    c = PolicyClient(srv.address)
    same(c.propose(obs, INTENT, 4, seed=9), local.propose(obs, INTENT, 4, np.random.default_rng(9)))
    c.close()


def test_lime_checkpoint_remote_equals_local():
    import torch

    from lime_sim.policy.lime import DEFAULT_CHECKPOINT

    if not (DEFAULT_CHECKPOINT / "config.json").is_file():
        pytest.skip("no shipped LIME checkpoint")
    torch.set_num_threads(1)
    spec = f"lime@{DEFAULT_CHECKPOINT}"
    with PolicyServer.from_spec(spec, ServeConfig(port=0)) as srv:
        remote, local = make_policy(f"remote@{srv.address}"), make_policy(spec)
        assert remote.name == "lime" and remote.fields == ("rgb",) and not remote.privileged
        obs = observation(360, 640, seed=3)
        ra, la = np.random.default_rng(5), np.random.default_rng(5)
        for intent in ("look under the table", "go to the sofa"):
            a, b = remote.propose(obs, intent, 5, ra), local.propose(obs, intent, 5, la)
            same(a, b)
            assert isinstance(a.gain_text, str) and a.info["gain_ids"] == b.info["gain_ids"]
            assert repr(ra.bit_generator.state) == repr(la.bit_generator.state)
        # only the image travels (and the two small camera fields)
        assert set(encode_observation(obs, remote.fields)) == {"rgb", "intrinsics", "T_world_cam"}


def test_an_episode_through_the_server_equals_the_local_one(servers):
    from lime_sim.tasks import Component, EpisodeConfig, StopConfig, run_episode
    from lime_sim.tasks.records import strip_timing

    def ep(policy: str):
        cfg = EpisodeConfig(renderer="tiny", camera={"width": 160, "height": 90, "f": 75.0, "preview_width": 96},
                            embodiment="free_camera", policy=Component(name=policy), n_samples=3,
                            stop=StopConfig(max_steps=2), strategy={"name": "novelty"})
        r = run_episode(cfg)
        assert r.status == "ok", r.error
        return {k: v for k, v in strip_timing(dataclasses.asdict(r)).items() if k != "policy"}

    assert ep(f"remote@{servers['explorer'].address}") == ep("explorer")


# ------------------------------------------------------------------------------------------- load
def test_bounded_load_four_clients(servers):
    threads, per = 4, 200
    obs, lat, errors = observation(), [], []
    lock = threading.Lock()

    def worker(k: int) -> None:
        c = PolicyClient(servers["random"].address, timeout_s=20.0)
        rng = np.random.default_rng(k)
        try:
            for _ in range(per):
                t0 = time.perf_counter()
                p = c.propose(obs, INTENT, 5, rng)
                dt = (time.perf_counter() - t0) * 1e3
                with lock:
                    lat.append(dt)
                assert p.n == 5
        except Exception as e:
            with lock:
                errors.append(repr(e))
        finally:
            c.close()

    t0 = time.perf_counter()
    ts = [threading.Thread(target=worker, args=(k,)) for k in range(threads)]
    for t in ts:
        t.start()
    for t in ts:
        t.join(60)
    wall = time.perf_counter() - t0
    print(f"\nload: {threads} clients × {per} requests ({W}×{H}, full observation) in {wall:.1f} s: "
          f"p50 {np.percentile(lat, 50):.2f} ms, p99 {np.percentile(lat, 99):.2f} ms, {len(errors)} errors")
    assert errors == [] and len(lat) == threads * per


# ------------------------------------------------------------------------------------------- fuzz
def _valid(rng_state=None) -> dict:
    return {"type": "propose", "obs": encode_observation(observation(), ["rgb", "depth", "seg", "extras"]), "intent": INTENT,
            "n": 3, "rng": rng_state or wire.rng_state(np.random.default_rng(0))}


def _fuzz_cases(max_bytes: int) -> list[tuple[str, bytes | str, set[int]]]:
    import msgpack

    good = _valid()
    packed = wire.pack(good)

    def m(**kw) -> bytes:
        return wire.pack({**good, **kw})

    def o(**kw) -> bytes:
        return wire.pack({**good, "obs": {**good["obs"], **kw}})

    rgb = good["obs"]["rgb"]
    return [
        ("garbage", b"\xc1\xff\x00garbage" * 10, {400}),
        ("empty", b"", {400}),
        ("text frame", "hello", {415}),
        ("truncated", packed[: len(packed) // 2], {400}),
        ("trailing bytes", packed + b"\x00", {400}),
        ("not a map", msgpack.packb([1, 2, 3]), {400}),
        ("unknown type", m(type="explode"), {400}),
        ("missing intent", wire.pack({k: v for k, v in good.items() if k != "intent"}), {400}),
        ("missing obs", wire.pack({k: v for k, v in good.items() if k != "obs"}), {400}),
        ("missing rng and seed", wire.pack({k: v for k, v in good.items() if k != "rng"}), {400}),
        ("missing depth", wire.pack({**good, "obs": {k: v for k, v in good["obs"].items() if k != "depth"}}), {400}),
        ("intent int", m(intent=5), {400}),
        ("intent blank", m(intent="   "), {400}),
        ("intent too long", m(intent="x" * 10_000), {413}),
        ("n string", m(n="3"), {400}),
        ("n bool", m(n=True), {400}),
        ("n zero", m(n=0), {400}),
        ("n huge", m(n=10**12), {413}),
        ("n beyond int64", m(n=2**70), {413}),
        ("seed negative", wire.pack({**{k: v for k, v in good.items() if k != "rng"}, "seed": -1}), {400}),
        ("rng garbage", m(rng={"bit_generator": "PCG64", "state": [1, 2]}), {400}),
        ("rng unknown", m(rng={"bit_generator": "Evil", "state": {}}), {400}),
        ("rgb float32", o(rgb=wire.to_wire(np.zeros((H, W, 3), np.float32))), {400}),
        ("rgb 4 channels", o(rgb=wire.to_wire(np.zeros((H, W, 4), np.uint8))), {400}),
        ("rgb 2-D", o(rgb=wire.to_wire(np.zeros((H, W), np.uint8))), {400}),
        ("rgb empty", o(rgb=wire.to_wire(np.zeros((0, W, 3), np.uint8))), {400}),
        ("rgb as list", o(rgb=[[1, 2, 3]]), {400}),
        ("rgb too wide", o(rgb=wire.to_wire(np.zeros((1, 5000, 3), np.uint8))), {413}),
        ("rgb bad marker", o(rgb={**rgb, "data": bytes(rgb["data"])[:-1]}), {400}),
        ("rgb object dtype", o(rgb={**rgb, "dtype": "|O"}), {400}),
        ("intrinsics size", o(intrinsics=[W + 1, H, 60.0, 60.0, 63.5, 35.5]), {400}),
        ("intrinsics nan", o(intrinsics=[W, H, float("nan"), 60.0, 63.5, 35.5]), {400}),
        ("intrinsics focal", o(intrinsics=[W, H, -1.0, 60.0, 63.5, 35.5]), {400}),
        ("pose shape", o(T_world_cam=wire.to_wire(np.eye(3))), {400}),
        ("pose inf", o(T_world_cam=wire.to_wire(np.full((4, 4), np.inf))), {400}),
        ("depth shape", o(depth=wire.to_wire(np.zeros((H, W + 1), np.float32))), {400}),
        ("seg float", o(seg=wire.to_wire(np.zeros((H, W), np.float32))), {400}),
        ("extras list", o(extras=[1]), {400}),
        ("oracle without target", o(extras={}), {422}),  # well-formed, but the served oracle refuses it
        ("deep nesting", b"\x91" * 5000 + b"\xc0", {400}),
        ("oversized", m(pad=b"\x00" * (max_bytes + 10)), {413}),
    ]


def test_fuzzed_requests_get_4xx_and_the_server_keeps_answering():
    from websockets.sync.client import connect

    max_bytes = 2**20
    with PolicyServer.from_spec("oracle", ServeConfig(port=0, max_bytes=max_bytes)) as srv:
        with connect(f"ws://{srv.address}", compression=None, max_size=None, open_timeout=5) as ws:
            assert wire.unpack(ws.recv(timeout=5))["type"] == "hello"
            for what, data, codes in _fuzz_cases(max_bytes):
                ws.send(data)
                reply = wire.unpack(ws.recv(timeout=10))
                code = reply.get("error", {}).get("code")
                assert code in codes, (what, reply)
                assert isinstance(reply["error"]["message"], str) and reply["error"]["message"]
            ws.send(wire.pack(_valid()))  # the same connection still works
            assert wire.unpack(ws.recv(timeout=10))["proposal"]["T_cam_target"].shape == (3, 4, 4)
        # beyond twice the limit the websocket layer closes the connection (1009) …
        with connect(f"ws://{srv.address}", compression=None, max_size=None, open_timeout=5) as ws:
            ws.recv(timeout=5)
            ws.send(b"\x00" * (2 * max_bytes + 1))
            with pytest.raises(Exception, match=r"1009|too big"):
                ws.recv(timeout=10)
        # … and the server answers the next client
        remote = make_policy(f"remote@{srv.address}")
        assert remote.propose(observation(), INTENT, 2, np.random.default_rng(0)).n == 2
        # the client refuses to send what the server would refuse, with the code
        big = observation(1000, 1000)
        with pytest.raises(RemotePolicyError, match="exceeds the server's limit") as e:
            remote.propose(big, INTENT, 2, np.random.default_rng(0))
        assert e.value.code == 413 and srv.address in str(e.value)
        with pytest.raises(RemotePolicyError, match=r"\(413\).*samples"):
            remote.propose(observation(), INTENT, 5000, np.random.default_rng(0))


def test_server_handle_never_raises_on_random_bytes():
    srv = PolicyServer.from_spec("random", ServeConfig(port=0))
    rng = np.random.default_rng(0)
    packed = wire.pack(_valid())
    for i in range(300):
        if i % 2:
            data = rng.bytes(int(rng.integers(0, 200)))
        else:  # a valid message with a few bytes flipped
            b = bytearray(packed)
            for j in rng.integers(0, len(b), size=3):
                b[j] = int(rng.integers(0, 256))
            data = bytes(b)
        reply = wire.unpack(srv.handle(data))
        assert "proposal" in reply or 400 <= reply["error"]["code"] < 600
    assert "proposal" in wire.unpack(srv.handle(packed))


# -------------------------------------------------------------------------------- failures, time-outs
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_no_server_is_a_clear_error_fast():
    port = _free_port()
    t0 = time.perf_counter()
    with pytest.raises(RemotePolicyError, match=f"127.0.0.1:{port}.*connection refused"):
        make_policy(f"remote@127.0.0.1:{port}")
    assert time.perf_counter() - t0 < 5


def test_a_silent_listener_hits_the_connect_timeout():
    with socket.socket() as s:  # accepts TCP (backlog) but never speaks websocket
        s.bind(("127.0.0.1", 0))
        s.listen(4)
        port = s.getsockname()[1]
        t0 = time.perf_counter()
        with pytest.raises(RemotePolicyError, match=f"127.0.0.1:{port}.*connect timeout"):
            PolicyClient(f"127.0.0.1:{port}", connect_timeout_s=0.5)
        assert time.perf_counter() - t0 < 3


class _SlowConfig:
    observation_fields: ClassVar[tuple[str, ...]] = ("rgb",)


class _SlowPolicy:
    name = "slow"

    def __init__(self) -> None:
        self.release = threading.Event()

    def propose(self, observation, intent, n_samples, rng):
        self.release.wait(10)
        return make_policy("random").propose(observation, intent, n_samples, rng)


def test_a_stuck_server_hits_the_receive_timeout_and_the_client_recovers():
    pol = _SlowPolicy()
    with PolicyServer(pol, "slow", ServeConfig(port=0), _SlowConfig()) as srv:  # type: ignore[arg-type]
        c = PolicyClient(srv.address, timeout_s=0.5)
        rng = np.random.default_rng(0)
        before = repr(rng.bit_generator.state)
        t0 = time.perf_counter()
        with pytest.raises(RemotePolicyError, match=f"{srv.address}.*no reply within the time-out of 0.5 s"):
            c.propose(observation(), INTENT, 2, rng)
        assert time.perf_counter() - t0 < 3
        assert repr(rng.bit_generator.state) == before  # a failed call leaves the generator alone
        pol.release.set()
        assert c.propose(observation(), INTENT, 2, rng).n == 2  # a fresh connection, a normal answer
        c.close()


def test_a_killed_server_makes_the_episode_fail_clearly():
    with spawn_server("random", env={"OMP_NUM_THREADS": "1"}) as proc:
        remote = make_policy(f"remote@{proc.address}", timeout_s=5.0, connect_timeout_s=2.0)
        obs, rng = observation(), np.random.default_rng(0)
        assert remote.propose(obs, INTENT, 3, rng).n == 3
        proc.kill()
        t0 = time.perf_counter()
        with pytest.raises(RemotePolicyError, match=proc.address) as e:
            remote.propose(obs, INTENT, 3, rng)
        assert time.perf_counter() - t0 < 5 + 2
        assert "refused" in str(e.value) or "dropped" in str(e.value)


def test_serve_cli_usage_errors():
    from typer.testing import CliRunner

    from lime_sim.cli.main import app

    r = CliRunner().invoke(app, ["serve", "--policy", "random@x", "--port", "0"])
    assert r.exit_code == 2 and "takes no @ARG" in r.output
    r = CliRunner().invoke(app, ["serve", "--policy", "lime@/nonexistent/ckpt", "--port", "0"])
    assert r.exit_code == 2 and "/nonexistent/ckpt" in r.output
