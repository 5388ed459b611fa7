"""Serving a built ``Policy`` over a WebSocket, for clients that use it as ``remote://host:port``.

``ood-bench serve --policy NAME`` builds the policy (``registry.make_policy``) and hands it to ``serve``.
Every connection gets its own ``fork()`` of the served policy, i.e. its own episode state (gripper,
history, PRNG, policy state) built from the same config; the learned adapters' forks share one loaded model.
Model calls are serialised by one lock (one model, one GPU), while the connections themselves are served in
parallel threads, so several runner workers can use one server at once. With ``max_batch`` > 1 and a policy
that batches (``batching.py``), the concurrent ``act`` requests of the connections are gathered into one
forward pass (at most ``max_batch``, waiting at most ``max_wait_ms`` for more). An exception inside the policy
is sent back to the client, which raises it (``client.py``); a malformed message gets an error reply.

Access: a server listening on an address other than loopback needs a shared token (``token``; the CLI takes
``--token`` or ``$OOD_BENCH_TOKEN``), unless started with ``insecure=True``. Clients send it in the handshake
(``Authorization: Bearer TOKEN``); a connection without the right one is refused with HTTP 401 before any
policy is forked or called.

Messages are msgpack with numpy arrays (``wire.py``), without per-message compression.
"""

from __future__ import annotations

import hmac
import http
import ipaddress
import logging
import socket
import threading
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from websockets.exceptions import ConnectionClosed
from websockets.sync.server import Server, ServerConnection
from websockets.sync.server import serve as websocket_serve

from ..base import Policy, PolicyError, one_line
from ..batching import DEFAULT_MAX_WAIT_MS, Batcher
from . import wire
from .client import CLOSE_TIMEOUT_S, DEFAULT_PORT, KEEPALIVE, MAX_MESSAGE_BYTES, TOKEN_ENV, authorization_header

logger = logging.getLogger(__name__)


def is_loopback(host: str) -> bool:
    """True when ``host`` (an address or a name) is reachable from this machine only."""
    if host in ("", "0.0.0.0", "::"):  # every interface
        return False
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass
    try:
        addresses = {info[4][0] for info in socket.getaddrinfo(host, None)}
    except OSError:
        return False
    return bool(addresses) and all(ipaddress.ip_address(a.split("%")[0]).is_loopback for a in addresses)


class PolicyHost:
    """One built policy serving many episode streams: a fork each, model calls under one lock, acts batched."""

    def __init__(self, policy: Policy, max_batch: int = 1, max_wait_ms: float = DEFAULT_MAX_WAIT_MS) -> None:
        if not isinstance(policy, Policy):
            raise PolicyError(f"serve a built Policy (registry.make_policy(name)), not {type(policy).__name__}")
        if max_batch < 1 or max_wait_ms < 0:
            raise PolicyError(f"max_batch must be >= 1 and max_wait_ms >= 0, got {max_batch} and {max_wait_ms}")
        self.prototype = policy
        self.max_batch, self.max_wait_ms = int(max_batch), float(max_wait_ms)
        self._lock = threading.RLock()  # every call into the model
        self._prepare_lock = threading.Lock()  # batched acts' pre-model work (tokenizers are not thread-safe)
        self._count_lock = threading.Lock()
        self._streams = 0
        self.acts = 0  # act requests answered
        self.batcher = None
        if self.max_batch > 1 and policy.can_batch:
            self.batcher = Batcher(self._infer_batch, self.max_batch, self.max_wait_ms / 1000.0, lambda: self._streams)

    def open(self) -> Policy:
        """A fork for a new episode stream."""
        with self._lock:
            fork = self.prototype.fork()
            self._streams += 1
        return fork

    def close(self, fork: Policy) -> None:
        with self._lock:
            self._streams -= 1
        fork.close()

    def shutdown(self) -> None:
        if self.batcher is not None:
            self.batcher.close()

    def describe(self, fork: Policy) -> dict[str, Any]:
        batching = {"max_batch": self.max_batch if self.batcher else 1, "max_wait_ms": self.max_wait_ms}
        return {**fork.describe(), "serving": batching}

    def call(self, fork: Policy, op: str, args: Mapping[str, Any]) -> Any:
        if op == "act" and self.batcher is not None:
            observation = args.get("observation")
            if isinstance(observation, Mapping) and fork.starts_new_episode(observation):
                with self._lock:  # a reset may call the model (RT-1-X traces its graph)
                    fork.reset(str(observation["instruction"]))
            with self._prepare_lock:
                request = fork.prepare(args["observation"])
            action = fork.finish(self.batcher.submit(request))
            with self._count_lock:
                self.acts += 1
            return {"action": np.asarray(action, dtype=np.float64), "terminate": bool(fork.should_terminate())}
        with self._lock:
            if op == "hello":
                return {"protocol": wire.PROTOCOL_VERSION, "policy": self.describe(fork)}
            if op == "describe":
                return self.describe(fork)
            if op == "reset":
                fork.reset(str(args["instruction"]))
                return None
            if op == "act":
                action = np.asarray(fork.act(args["observation"]), dtype=np.float64)
                self.acts += 1
                return {"action": action, "terminate": bool(fork.should_terminate())}
        raise PolicyError(f"unknown request {op!r}")

    def _infer_batch(self, requests: list) -> list:
        with self._lock:
            return self.prototype.infer_batch(requests)


class PolicyServer:
    """Serves a built policy on ``host:port``; port 0 picks a free one. The caller closes the policy."""

    def __init__(self, policy: Policy, host: str = "127.0.0.1", port: int = DEFAULT_PORT, *, token: str | None = None,
                 insecure: bool = False, max_batch: int = 1, max_wait_ms: float = DEFAULT_MAX_WAIT_MS) -> None:
        self.check_access(host, token, insecure)
        self.host_of_policy = PolicyHost(policy, max_batch=max_batch, max_wait_ms=max_wait_ms)
        self.prototype = policy
        self._authorization = authorization_header(token) if token else None
        try:
            self._server: Server = websocket_serve(
                self._handle, host, port, max_size=MAX_MESSAGE_BYTES, compression=None, close_timeout=CLOSE_TIMEOUT_S,
                process_request=self._check_token if token else None, ping_interval=KEEPALIVE,
            )
        except OSError as exc:
            self.host_of_policy.shutdown()
            raise PolicyError(f"cannot listen on {host}:{port} ({one_line(exc)})") from exc
        self.host, self.port = self._server.socket.getsockname()[:2]
        self._state_lock = threading.Lock()
        self._serving = self._closed = False

    @staticmethod
    def check_access(host: str, token: str | None, insecure: bool) -> None:
        """Refuse to serve off loopback without a token, unless ``insecure``."""
        if not token and not insecure and not is_loopback(host):
            raise PolicyError(f"serving on {host} (not loopback) needs a shared token: pass --token TOKEN or set "
                              f"{TOKEN_ENV} (clients set the same {TOKEN_ENV}), or --insecure to let anyone who "
                              f"reaches the port use the policy")

    @property
    def uri(self) -> str:
        return f"remote://{self.host}:{self.port}"

    def about(self) -> str:
        """Who may connect and how requests are batched, in words (``ood-bench serve`` prints it)."""
        access = ("token required" if self._authorization else
                  "no token: loopback only" if is_loopback(self.host) else "no token (--insecure): open to anyone")
        host, batcher = self.host_of_policy, self.host_of_policy.batcher
        if batcher is not None:
            batching = f"batching up to {batcher.max_batch} requests, waiting at most {host.max_wait_ms:g} ms for them"
        elif host.max_batch > 1:
            batching = "one request at a time: the policy has no batched call"
        else:
            batching = "one request at a time"
        return f"{access}; {batching}"

    @property
    def batch_sizes(self) -> dict[int, int]:
        """Forward passes by batch size so far (empty when the server does not batch)."""
        batcher = self.host_of_policy.batcher
        return dict(batcher.batch_sizes) if batcher is not None else {}

    def summary(self) -> str:
        """What was served, in words (``ood-bench serve`` prints it when stopped)."""
        sizes = self.batch_sizes
        if not sizes:
            return f"answered {self.host_of_policy.acts} act requests one at a time"
        passes = ", ".join(f"{count} of {size} request{'s' if size > 1 else ''}"
                           for size, count in sorted(sizes.items(), reverse=True))
        return f"answered {self.host_of_policy.acts} act requests in {sum(sizes.values())} forward passes: {passes}"

    def serve_forever(self) -> None:
        with self._state_lock:
            if self._closed:
                return
            self._serving = True
        self._server.serve_forever()

    def shutdown(self) -> None:
        """Stop accepting, close the connections, wait for their handlers (the policy stays open)."""
        with self._state_lock:
            already, self._closed = self._closed, True
        if not already:
            if self._serving:
                self._server.shutdown()
            else:  # never served: websockets' shutdown would wait for serve_forever
                self._server.socket.close()
            self.host_of_policy.shutdown()

    def __enter__(self) -> PolicyServer:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.shutdown()

    def _check_token(self, connection: ServerConnection, request: Any):
        given = request.headers.get("Authorization", "")
        if hmac.compare_digest(given.encode(), self._authorization.encode()):
            return None
        logger.warning("refused %s: %s token", connection.remote_address, "wrong" if given else "no")
        return connection.respond(http.HTTPStatus.UNAUTHORIZED, "wrong or missing token\n")

    def _handle(self, connection: ServerConnection) -> None:
        peer = connection.remote_address
        try:
            policy = self.host_of_policy.open()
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
            self.host_of_policy.close(policy)
            logger.info("client %s disconnected", peer)

    def _dispatch(self, policy: Policy, data: bytes) -> bytes:
        message_id = None
        try:
            try:
                message = wire.unpack(data)
            except Exception as exc:  # noqa: BLE001 - msgpack raises several kinds
                raise PolicyError(f"malformed message ({type(exc).__name__}: {one_line(exc)})") from None
            if not isinstance(message, dict):
                raise PolicyError(f"expected a request map, got {type(message).__name__}")
            message_id = message.get("id")
            args = message.get("args") or {}
            if not isinstance(args, Mapping):
                raise PolicyError(f"request args must be a map, got {type(args).__name__}")
            return wire.reply_ok(message_id, self.host_of_policy.call(policy, message.get("op"), args))
        except Exception as exc:  # reported to the client, which raises it there
            logger.warning("policy call failed: %s: %s", type(exc).__name__, exc)
            try:
                return wire.reply_error(message_id, exc)
            except Exception:  # an id msgpack cannot encode
                return wire.reply_error(None, exc)


def serve(
    policy: Policy,
    host: str = "127.0.0.1",
    port: int = DEFAULT_PORT,
    *,
    token: str | None = None,
    insecure: bool = False,
    max_batch: int = 1,
    max_wait_ms: float = DEFAULT_MAX_WAIT_MS,
    on_ready: Callable[[PolicyServer], None] | None = None,
) -> PolicyServer:
    """Serve ``policy`` until interrupted (blocking). ``on_ready`` gets the listening server; the stopped server
    is returned (its ``summary()`` says what it served)."""
    server = PolicyServer(policy, host, port, token=token, insecure=insecure, max_batch=max_batch,
                          max_wait_ms=max_wait_ms)
    logger.info("serving %s on %s", server.prototype.describe().get("name"), server.uri)
    try:
        if on_ready is not None:
            on_ready(server)
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.shutdown()
    return server


class ServingActor:
    """A policy built and served inside another process (``run --executor ray --serve-policy`` makes this a Ray
    actor on a GPU node): listening on all interfaces, a token required, served from a thread."""

    def __init__(self, config: Mapping[str, Any], token: str, max_batch: int, max_wait_ms: float) -> None:
        from ..registry import build_policy

        self.policy = build_policy(dict(config))
        self.server = PolicyServer(self.policy, "0.0.0.0", 0, token=token, max_batch=max_batch, max_wait_ms=max_wait_ms)
        self._thread = threading.Thread(target=self.server.serve_forever, name="policy-server", daemon=True)
        self._thread.start()

    def uri(self) -> str:
        """remote://NODE:PORT, the node's address as its Ray cluster knows it."""
        import ray

        return f"remote://{ray.util.get_node_ip_address()}:{self.server.port}"
