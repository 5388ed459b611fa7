"""Message encoding of the remote-policy protocol: msgpack with numpy arrays.

A numpy array (or numpy scalar) travels as a map ``{"__ndarray__": True, "dtype": str,
"shape": [...], "data": bytes}`` (C order) and comes back as an array of the same dtype and
shape (a scalar as a numpy scalar). Dicts, lists, str, bytes, int, float, bool and None nest
freely; tuples come back as lists. Object arrays are refused.

Requests and replies (one request in flight per connection; ``id`` echoes the request's):

    request  {"id": int, "op": "hello" | "reset" | "act" | "describe", "args": {...}}
    reply    {"id": int, "ok": True, "result": ...}
             {"id": int, "ok": False, "error": {"type": "ValueError", "message": "..."}}
"""

from __future__ import annotations

from typing import Any

import msgpack
import numpy as np

PROTOCOL_VERSION = 1
ARRAY_TAG = "__ndarray__"


def _encode_default(obj: Any) -> Any:
    if isinstance(obj, (np.ndarray, np.generic)):
        array = np.asarray(obj)
        if array.dtype.hasobject:
            raise TypeError("object arrays cannot be sent to a remote policy")
        return {
            ARRAY_TAG: True,
            "dtype": array.dtype.str,
            "shape": list(array.shape),
            "data": np.ascontiguousarray(array).tobytes(),
            "scalar": isinstance(obj, np.generic),
        }
    raise TypeError(f"cannot encode {type(obj).__name__} for a remote policy")


def _decode_hook(obj: dict) -> Any:
    if obj.get(ARRAY_TAG) is True:
        array = np.frombuffer(obj["data"], dtype=np.dtype(obj["dtype"])).reshape(obj["shape"]).copy()
        return array[()] if obj.get("scalar") else array
    return obj


def pack(message: Any) -> bytes:
    return msgpack.packb(message, default=_encode_default, use_bin_type=True)


def unpack(data: bytes) -> Any:
    if isinstance(data, str):
        raise ValueError("expected a binary message")
    return msgpack.unpackb(data, object_hook=_decode_hook, raw=False, strict_map_key=False)


def request(message_id: int, op: str, **args: Any) -> bytes:
    return pack({"id": message_id, "op": op, "args": args})


def reply_ok(message_id: int | None, result: Any) -> bytes:
    return pack({"id": message_id, "ok": True, "result": result})


def reply_error(message_id: int | None, exc: BaseException) -> bytes:
    return pack({"id": message_id, "ok": False, "error": {"type": type(exc).__name__, "message": str(exc)}})
