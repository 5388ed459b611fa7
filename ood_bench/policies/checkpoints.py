"""Where a checkpoint setting points: a local directory or a model-hub id (cached, or reachable in seconds)."""

from __future__ import annotations

import os
import socket
from pathlib import Path
from urllib.parse import urlsplit

from .base import PolicyUnavailable, one_line

CHECKPOINT_DIR_ENV = "OOD_BENCH_CHECKPOINT_DIR"


def local_checkpoint(value: str) -> Path | None:
    """The local directory ``value`` names, or None.

    ``value`` is tried as a path (``~`` expanded, relative to the working directory), then
    relative to ``$OOD_BENCH_CHECKPOINT_DIR`` when that is set.
    """
    path = Path(value).expanduser()
    if path.exists():
        return path
    root = os.environ.get(CHECKPOINT_DIR_ENV)
    if root and not path.is_absolute():
        candidate = Path(root).expanduser() / path
        if candidate.exists():
            return candidate
    return None


def looks_like_path(value: str) -> bool:
    """True for values that can only be a filesystem path, never a hub id ``owner/name``."""
    return (
        value.startswith(("/", "./", "../", "~"))
        or value.count("/") > 1
        or os.sep != "/" and os.sep in value
    )


HUB_PROBE_TIMEOUT_S = 5.0
PROXY_VARIABLES = ("HTTPS_PROXY", "https_proxy", "ALL_PROXY", "all_proxy")


def hub_snapshot(repo_id: str, *, label: str) -> str | None:
    """Where a Hugging Face model id can be loaded from, decided in seconds, never after minutes of retries.

    Returns the cached snapshot folder when the id is in the Hugging Face cache (loaded from disk: no
    network call, online or not), None when it is not cached but the hub answers (the framework then
    downloads it), and raises PolicyUnavailable with one line naming the fix when it is neither cached nor
    reachable (``HF_HUB_OFFLINE`` set, or no connection to the hub within a few seconds). Behind a proxy
    the connection is left to the framework.
    """
    try:
        import huggingface_hub
        from huggingface_hub import constants
    except ImportError:  # the framework's own import check names the missing extra
        return None
    try:
        return huggingface_hub.snapshot_download(repo_id, local_files_only=True)
    except Exception:  # noqa: BLE001 - LocalEntryNotFoundError, or a half-written cache entry: not cached
        pass
    cache = constants.HF_HUB_CACHE
    fix = (
        f"download it where there is internet (`huggingface-cli download {repo_id}`) into the Hugging Face cache "
        f"({cache}; HF_HOME / HF_HUB_CACHE move it), or pass --checkpoint PATH to a local copy"
    )
    if constants.HF_HUB_OFFLINE:
        raise PolicyUnavailable(f"{label} checkpoint {repo_id!r} is not cached and HF_HUB_OFFLINE is set: {fix}")
    if any(os.environ.get(name) for name in PROXY_VARIABLES):
        return None
    endpoint = urlsplit(constants.ENDPOINT)
    host = endpoint.hostname or "huggingface.co"
    port = endpoint.port or (80 if endpoint.scheme == "http" else 443)
    try:
        socket.create_connection((host, port), timeout=HUB_PROBE_TIMEOUT_S).close()
    except OSError as exc:
        raise PolicyUnavailable(
            f"{label} checkpoint {repo_id!r} is not cached and {host} cannot be reached "
            f"({type(exc).__name__}: {one_line(exc)}): {fix}"
        ) from None
    return None
