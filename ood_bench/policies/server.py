"""Serving a built ``Policy`` over a WebSocket, for clients that use it as ``remote://host:port``.

``ood-bench serve --policy NAME`` builds the policy (``registry.make_policy``) and hands it to ``serve``.
Every connection gets its own ``fork()`` of the served policy, i.e. its own episode state (gripper,
history, PRNG) built from the same config; the learned adapters' forks share one loaded model. Calls into
policies are serialised by one lock (one model, one GPU), while the connections themselves are served in
parallel threads, so several runner workers can use one server at once. An exception inside the policy is
sent back to the client, which raises it (``client.py``).

Messages are msgpack with numpy arrays (``wire.py``), without per-message compression.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from websockets.exceptions import ConnectionClosed
from websockets.sync.server import Server, ServerConnection
from websockets.sync.server import serve as websocket_serve

from . import wire
from .base import Policy, PolicyError, one_line
from .client import CLOSE_TIMEOUT_S, DEFAULT_PORT, MAX_MESSAGE_BYTES

logger = logging.getLogger(__name__)


class PolicyServer:
    """Serves a built policy on ``host:port``; port 0 picks a free one. The caller closes the policy."""

    def __init__(self, policy: Policy, host: str = "127.0.0.1", port: int = DEFAULT_PORT) -> None:
        if not isinstance(policy, Policy):
            raise PolicyError(f"serve a built Policy (registry.make_policy(name)), not {type(policy).__name__}")
        self.prototype = policy
        self._lock = threading.Lock()
        self._server: Server = websocket_serve(
            self._handle, host, port, max_size=MAX_MESSAGE_BYTES, compression=None, close_timeout=CLOSE_TIMEOUT_S
        )
        self.host, self.port = self._server.socket.getsockname()[:2]

    @property
    def uri(self) -> str:
        return f"remote://{self.host}:{self.port}"

    def serve_forever(self) -> None:
        self._server.serve_forever()

    def shutdown(self) -> None:
        """Stop accepting, close the connections, wait for their handlers (the policy stays open)."""
        self._server.shutdown()

    def __enter__(self) -> PolicyServer:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.shutdown()

    def _handle(self, connection: ServerConnection) -> None:
        peer = connection.remote_address
        try:
            with self._lock:
                policy = self.prototype.fork()
        except Exception as exc:
            logger.exception("cannot create a policy for %s", peer)
            connection.close(code=1011, reason=one_line(f"{type(exc).__name__}: {exc}")[:120])
            return
        logger.info("client %s connected", peer)
        try:
            for message in connection:
                connection.send(self._dispatch(policy, message))
        except ConnectionClosed:
            pass
        finally:
            policy.close()
            logger.info("client %s disconnected", peer)

    def _dispatch(self, policy: Policy, data: bytes) -> bytes:
        message_id = None
        try:
            message = wire.unpack(data)
            message_id = message.get("id")
            with self._lock:
                result = _run(policy, message["op"], message.get("args") or {})
            return wire.reply_ok(message_id, result)
        except Exception as exc:  # reported to the client, which raises it there
            logger.warning("policy call failed: %s: %s", type(exc).__name__, exc)
            return wire.reply_error(message_id, exc)


def _run(policy: Policy, op: str, args: Mapping[str, Any]) -> Any:
    if op == "hello":
        return {"protocol": wire.PROTOCOL_VERSION, "policy": policy.describe()}
    if op == "reset":
        policy.reset(str(args["instruction"]))
        return None
    if op == "act":
        action = np.asarray(policy.act(args["observation"]), dtype=np.float64)
        return {"action": action, "terminate": bool(policy.should_terminate())}
    if op == "describe":
        return policy.describe()
    raise PolicyError(f"unknown request {op!r}")


def serve(
    policy: Policy,
    host: str = "127.0.0.1",
    port: int = DEFAULT_PORT,
    *,
    on_ready: Callable[[PolicyServer], None] | None = None,
) -> None:
    """Serve ``policy`` until interrupted (blocking). ``on_ready`` gets the listening server."""
    server = PolicyServer(policy, host, port)
    logger.info("serving %s on %s", server.prototype.describe().get("name"), server.uri)
    try:
        if on_ready is not None:
            on_ready(server)
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.shutdown()
