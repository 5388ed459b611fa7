"""The client of a served policy: ``remote://host:port`` used as a ``Policy``.

Run the model where the GPU is (``ood-bench serve --policy openvla --port 8765``, see ``server.py``) and
the simulator anywhere (``ood-bench run --policy remote://gpu-box:8765 ...``). The client implements the
same ``Policy`` protocol, so the runner cannot tell the difference. An exception inside the served policy
is raised here as ``PolicyError`` (or the same ``PolicyError`` subclass) with the server's message.

A reply that takes longer than ``timeout_s`` raises ``PolicyTimeout``; a refused or
dropped connection raises ``PolicyConnectionError``. After either, the connection is closed (a
late reply must not be taken for the next one); ``reset()`` connects again, since a new episode
needs no old state.

A server that asks for a shared token gets it in the handshake (``token``, default ``$OOD_BENCH_TOKEN``); one
that refuses it raises ``PolicyConnectionError`` saying so.

Messages are msgpack with numpy arrays (``wire.py``), without per-message compression.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from contextlib import ExitStack
from typing import Any
from urllib.parse import urlsplit

import numpy as np
from websockets.exceptions import InvalidStatus, WebSocketException
from websockets.sync.client import connect

from .. import base
from ..base import Policy, PolicyConnectionError, PolicyError, PolicyTimeout, one_line
from . import wire

DEFAULT_PORT = 8765
MAX_MESSAGE_BYTES = 64 * 2**20  # one 640x512 RGB frame is ~1 MiB, websockets' default limit
CLOSE_TIMEOUT_S = 2.0
# No keepalive pings: every request has its own timeout, so a dead peer is found without them, and on a loaded
# machine (a policy computing, a scene being built) a ping left unanswered for 20 s dropped a healthy connection
KEEPALIVE = None
TOKEN_ENV = "OOD_BENCH_TOKEN"


def authorization_header(token: str) -> str:
    return f"Bearer {token}"


def parse_remote_uri(uri: str) -> tuple[str, int]:
    """(host, port) of ``remote://host:port`` (``ws://`` also accepted; port defaults to 8765)."""
    parts = urlsplit(uri)
    if parts.scheme not in ("remote", "ws") or not parts.hostname:
        raise PolicyError(f"expected remote://HOST:PORT, got {uri!r}")
    try:
        port = parts.port or DEFAULT_PORT
    except ValueError:
        raise PolicyError(f"bad port in {uri!r}") from None
    return parts.hostname, port


def _websocket_url(host: str, port: int) -> str:
    return f"ws://[{host}]:{port}" if ":" in host else f"ws://{host}:{port}"


class RemotePolicy(Policy):
    """Client of a ``PolicyServer``; one connection, one episode stream."""

    def __init__(self, uri: str, timeout_s: float = 120.0, connect_timeout_s: float = 10.0,
                 token: str | None = None) -> None:
        super().__init__({"name": uri, "adapter": "remote", "checkpoint": None})
        self.uri = uri
        self._token = token if token is not None else os.environ.get(TOKEN_ENV) or None
        self.host, self.port = parse_remote_uri(uri)
        self.address = f"{self.host}:{self.port}"
        self.timeout_s = float(timeout_s)
        self.connect_timeout_s = float(connect_timeout_s)
        self._connection = None
        self._connection_scope: ExitStack | None = None
        self._message_id = 0
        self._terminate = False
        self.server_description: dict[str, Any] = {}
        self._connect()

    # Connection ------------------------------------------------------------------------------

    def _connect(self) -> None:
        scope = ExitStack()  # connect() as a context manager: the form every websockets version supports
        try:
            self._connection = scope.enter_context(
                connect(
                    _websocket_url(self.host, self.port),
                    open_timeout=self.connect_timeout_s,
                    close_timeout=CLOSE_TIMEOUT_S,
                    max_size=MAX_MESSAGE_BYTES,
                    compression=None,
                    ping_interval=KEEPALIVE,
                    additional_headers={"Authorization": authorization_header(self._token)} if self._token else None,
                )
            )
            self._connection_scope = scope
        except InvalidStatus as exc:
            status = exc.response.status_code
            if status == 401:
                raise PolicyConnectionError(
                    f"remote policy at {self.address} refused the connection: "
                    f"{'wrong' if self._token else 'no'} token (set {TOKEN_ENV} to the server's --token)"
                ) from None
            raise PolicyConnectionError(f"remote policy at {self.address} refused the connection (HTTP {status})") from None
        except TimeoutError:
            raise PolicyTimeout(
                f"remote policy at {self.address} did not accept a connection within {self.connect_timeout_s:g} s"
            ) from None
        except (OSError, WebSocketException) as exc:  # refused, reset, or not a policy server
            raise PolicyConnectionError(
                f"cannot connect to remote policy at {self.address} ({one_line(exc)}); "
                f"is `ood-bench serve` running there?"
            ) from exc
        # the server builds this connection's policy before it answers: allow the connect timeout
        try:
            hello_timeout_s = max(self.timeout_s, self.connect_timeout_s)
            hello = self._call("hello", timeout_s=hello_timeout_s, protocol=wire.PROTOCOL_VERSION)
        except PolicyError:
            self._disconnect()
            raise
        if hello.get("protocol") != wire.PROTOCOL_VERSION:
            self._disconnect()
            raise PolicyConnectionError(
                f"remote policy at {self.address} speaks protocol {hello.get('protocol')}, "
                f"this client {wire.PROTOCOL_VERSION}: use the same ood-bench version on both sides"
            )
        self.server_description = hello.get("policy", {})

    def _disconnect(self) -> None:
        scope, self._connection_scope, self._connection = self._connection_scope, None, None
        if scope is not None:
            scope.close()

    def _call(self, op: str, timeout_s: float | None = None, **args: Any) -> Any:
        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        if self._connection is None:
            raise PolicyConnectionError(
                f"no connection to remote policy at {self.address} (closed after an error); reset() reconnects"
            )
        self._message_id += 1
        try:
            self._connection.send(wire.request(self._message_id, op, **args))
            data = self._connection.recv(timeout=timeout_s)
        except TimeoutError:
            self._disconnect()
            raise PolicyTimeout(f"remote policy at {self.address} did not answer {op} within {timeout_s:g} s") from None
        except (OSError, WebSocketException) as exc:  # ConnectionClosed above all
            self._disconnect()
            raise PolicyConnectionError(
                f"lost connection to remote policy at {self.address} during {op} ({one_line(exc)})"
            ) from exc
        reply = wire.unpack(data)
        if reply.get("id") != self._message_id:
            self._disconnect()
            raise PolicyConnectionError(f"remote policy at {self.address} answered out of order")
        if not reply.get("ok"):
            raise _remote_error(reply.get("error", {}), self.address, op)
        return reply.get("result")

    # Protocol --------------------------------------------------------------------------------

    def reset(self, instruction: str) -> None:
        if self._connection is None:
            self._connect()
        self._call("reset", instruction=instruction)
        self._instruction = instruction
        self._terminate = False

    def act(self, observation: Mapping[str, Any]) -> np.ndarray:
        result = self._call("act", observation=dict(observation))
        action = np.asarray(result["action"], dtype=np.float64)
        if action.shape != base.ACTION_SHAPE:
            raise PolicyError(f"remote policy at {self.address} returned an action of shape {action.shape}")
        self._terminate = bool(result["terminate"])
        return action

    def should_terminate(self) -> bool:
        return self._terminate

    @property
    def needs_image(self) -> bool:
        """Whether the served policy reads the image (servers that do not say are assumed to)."""
        return bool(self.server_description.get("needs_image", True))

    def fork(self) -> RemotePolicy:
        return RemotePolicy(self.uri, timeout_s=self.timeout_s, connect_timeout_s=self.connect_timeout_s,
                            token=self._token)

    def close(self) -> None:
        self._disconnect()

    def describe(self) -> dict[str, Any]:
        """The served policy's own description (its name, display name, config, protocol, ...), as the server
        sent it, with where it is served from (``address``) and this client's ``timeout_s``."""
        return {**self.server_description, "address": self.uri, "timeout_s": self.timeout_s}


def _remote_error(error: Mapping[str, Any], address: str, op: str) -> PolicyError:
    kind = str(error.get("type", "Exception"))
    cls = getattr(base, kind, None)
    if not (isinstance(cls, type) and issubclass(cls, PolicyError)):
        cls = PolicyError
    return cls(f"remote policy at {address} failed in {op}: {kind}: {error.get('message', '')}")
