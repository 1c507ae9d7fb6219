"""The wire format of the policy server: msgpack with numpy arrays as raw bytes + dtype + shape.

An array travels as the map ``{"__nd__": 1, "dtype": "<f8", "shape": [n, 4, 4], "data": <bytes>}``
(little-endian ``dtype.str``, C order), a numpy scalar as ``{"__np__": "<f8", "v": 1.5}``, and an
integer outside msgpack's 64-bit range (the 128-bit words of a PCG64 state) as ``{"__int__": "..."}``.
Nothing else is special, so any msgpack library can speak it; nothing is ever unpickled, and only
boolean, integer and floating dtypes are accepted. Decoding raises :class:`WireError` (a
``ValueError``) on anything malformed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Bumped when a message changes shape incompatibly; the server sends it in its hello.
PROTOCOL = 1

#: Error codes of ``{"error": {"code": ..., "message": ...}}`` replies, HTTP-style.
BAD_REQUEST = 400  # malformed msgpack, missing fields, wrong types, dtypes or shapes
PAYLOAD_TOO_LARGE = 413  # message bytes, image side, n_samples or intent length over the server's limits
UNSUPPORTED_MEDIA = 415  # a text frame: the protocol is binary msgpack
UNPROCESSABLE = 422  # well-formed, but the policy refused it (its own ValueError / TypeError)
INTERNAL = 500  # the policy failed unexpectedly; the server stays up

#: The environment variable the server (``lime-sim serve``) and the remote client read a token from.
TOKEN_ENV = "LIME_SIM_SERVE_TOKEN"


def check_token(token: object) -> str:
    """A usable token: 1–1024 visible ASCII characters (it travels in an HTTP header); ValueError otherwise."""
    if not isinstance(token, str) or not 0 < len(token) <= 1024 or not all(33 <= ord(c) <= 126 for c in token):
        raise ValueError("a token is 1–1024 visible ASCII characters, no spaces (e.g. python -c "
                         "'import secrets; print(secrets.token_urlsafe())')")
    return token


#: dtype kinds an array may have on the wire: bool, signed, unsigned, float.
_KINDS = frozenset("biuf")
_MAX_NDIM = 8
_INT_MIN, _INT_MAX = -(2**63), 2**64 - 1


class WireError(ValueError):
    """A message that is not valid on the wire."""


def _array(a: np.ndarray) -> dict:
    if a.dtype.kind not in _KINDS or a.dtype.fields is not None:
        raise TypeError(f"cannot send an array of dtype {a.dtype} (only bool, int, uint, float)")
    a = np.ascontiguousarray(a)
    if a.dtype.byteorder == ">":
        a = a.astype(a.dtype.newbyteorder("<"))
    # a memoryview is packed as bin without an extra bytes copy
    return {"__nd__": 1, "dtype": a.dtype.str, "shape": list(a.shape), "data": a.reshape(-1).data.cast("B") if a.size else b""}


def to_wire(obj: Any, path: str = "message") -> Any:
    """``obj`` as msgpack-able builtins (arrays, numpy scalars and big ints as the marker maps above).

    Raises ``TypeError`` naming ``path`` for anything else (objects, sets, non-string keys).
    """
    if obj is None or isinstance(obj, bool | str | float | bytes | memoryview):
        return obj
    if isinstance(obj, int):
        return obj if _INT_MIN <= obj <= _INT_MAX else {"__int__": str(obj)}
    if isinstance(obj, np.ndarray):
        return _array(obj)
    if isinstance(obj, np.generic):
        if obj.dtype.kind not in _KINDS:
            raise TypeError(f"{path}: cannot send a numpy scalar of dtype {obj.dtype}")
        return {"__np__": obj.dtype.str, "v": to_wire(obj.item(), path)}
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise TypeError(f"{path}: key {k!r} is not a string")
            out[k] = to_wire(v, f"{path}[{k!r}]")
        return out
    if isinstance(obj, list | tuple):
        return [to_wire(v, f"{path}[{i}]") for i, v in enumerate(obj)]
    raise TypeError(f"{path}: cannot send a {type(obj).__name__}")


def _dtype(s: Any) -> np.dtype:
    if not isinstance(s, str) or len(s) > 8:
        raise WireError(f"array dtype must be a short string like '<f8', got {s!r}")
    try:
        dt = np.dtype(s)
    except TypeError as e:
        raise WireError(f"unknown array dtype {s!r}") from e
    if dt.kind not in _KINDS or dt.fields is not None or dt.subdtype is not None:
        raise WireError(f"array dtype {s!r} is not allowed (only bool, int, uint, float)")
    return dt


def _hook(m: dict) -> Any:
    if "__nd__" in m:
        dt, shape, data = _dtype(m.get("dtype")), m.get("shape"), m.get("data")
        if (not isinstance(shape, list) or len(shape) > _MAX_NDIM
                or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in shape)):
            raise WireError(f"array shape must be a list of at most {_MAX_NDIM} non-negative ints, got {shape!r}")
        if not isinstance(data, bytes):
            raise WireError("array data must be bytes")
        n = int(np.prod(shape, dtype=np.float64)) if shape else 1
        if n * dt.itemsize != len(data):
            raise WireError(f"array of shape {shape} and dtype {dt.str} needs {n * dt.itemsize} bytes, got {len(data)}")
        # a writable copy: a local policy gets writable arrays too
        return np.frombuffer(data, dtype=dt).reshape(shape).copy()
    if "__np__" in m:
        dt = _dtype(m["__np__"])
        try:
            return dt.type(m.get("v"))
        except (TypeError, ValueError, OverflowError) as e:
            raise WireError(f"bad numpy scalar {m!r}: {e}") from e
    if "__int__" in m:
        s = m["__int__"]
        if not isinstance(s, str) or not 0 < len(s) <= 80 or not s.lstrip("-").isdigit():
            raise WireError(f"bad big integer {s!r}")
        return int(s)
    return m


def pack(obj: Any) -> bytes:
    """One message: ``to_wire`` then msgpack."""
    import msgpack

    return msgpack.packb(to_wire(obj), use_bin_type=True)


def unpack(data: bytes) -> Any:
    """Decode one message; :class:`WireError` for garbage, truncated input or a bad array."""
    import msgpack

    try:
        return msgpack.unpackb(data, raw=False, object_hook=_hook, strict_map_key=True)
    except WireError:
        raise
    except Exception as e:  # msgpack raises several types (ExtraData, FormatError, StackError, ValueError, ...)
        raise WireError(f"not a valid msgpack message: {type(e).__name__}: {e}") from None


# ------------------------------------------------------------------------------------------ rng
#: Bit generators whose state can travel (looked up by name, never evaluated).
BIT_GENERATORS = {c.__name__: c for c in (np.random.PCG64, np.random.PCG64DXSM, np.random.MT19937,
                                          np.random.Philox, np.random.SFC64)}


def rng_state(rng: np.random.Generator) -> dict:
    """The full state of ``rng``'s bit generator (``rng.bit_generator.state``), checked to be transmittable."""
    state = dict(rng.bit_generator.state)
    if state.get("bit_generator") not in BIT_GENERATORS:
        raise TypeError(f"cannot send the state of a {type(rng.bit_generator).__name__} bit generator "
                        f"(supported: {', '.join(BIT_GENERATORS)})")
    return state


#: Bounds of the state's integers that index into its buffers (numpy does not check them: MT19937 with
#: ``pos`` past 624 reads outside its key and can crash the process); any other integer is a 128-bit word.
_STATE_INT_RANGES = {"pos": (0, 624), "buffer_pos": (0, 4), "has_uint32": (0, 1), "uinteger": (0, 2**32 - 1)}
_WORD_RANGE = (0, 2**128 - 1)


def _check_state(ref: Any, got: Any, path: str) -> None:
    """``got`` has the layout of the reference state ``ref``: its keys, ints in range, arrays of its dtype and shape."""
    if isinstance(ref, dict):
        if not isinstance(got, dict) or set(got) != set(ref):
            keys = sorted(map(str, got)) if isinstance(got, dict) else type(got).__name__
            raise WireError(f"{path} must be a map with keys {sorted(ref)}, got {keys}")
        for k, v in ref.items():
            _check_state(v, got[k], f"{path}.{k}")
    elif isinstance(ref, np.ndarray):
        if not isinstance(got, np.ndarray) or got.dtype != ref.dtype or got.shape != ref.shape:
            what = f"{got.shape} {got.dtype}" if isinstance(got, np.ndarray) else type(got).__name__
            raise WireError(f"{path} must be a {ref.shape} {ref.dtype} array, got {what}")
    elif isinstance(ref, str):
        if got != ref:
            raise WireError(f"{path} must be {ref!r}, got {got!r}")
    else:
        lo, hi = _STATE_INT_RANGES.get(path.rsplit(".", 1)[-1], _WORD_RANGE)
        if isinstance(got, bool) or not isinstance(got, int | np.integer) or not lo <= int(got) <= hi:
            raise WireError(f"{path} must be an integer in [{lo}, {hi}], got {got!r}")


def generator_from_state(state: Any) -> np.random.Generator:
    """A Generator whose bit generator has exactly ``state``; :class:`WireError` when it is not a valid state.

    The state must have the layout numpy gives that bit generator (keys, integer ranges, array dtypes and
    shapes), checked before numpy sees it.
    """
    name = state.get("bit_generator") if isinstance(state, dict) else None
    if not isinstance(name, str) or name not in BIT_GENERATORS:
        raise WireError(f"rng must be a bit-generator state with bit_generator in {sorted(BIT_GENERATORS)}")
    bg = BIT_GENERATORS[name](0)
    _check_state(bg.state, state, "rng")
    try:
        bg.state = state  # type: ignore[assignment]
    except Exception as e:  # numpy raises several types (TypeError, ValueError, OverflowError, ...)
        raise WireError(f"bad {name} state: {type(e).__name__}: {e}") from None
    return np.random.Generator(bg)
