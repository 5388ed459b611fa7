"""The loop the request-file harnesses share: one SIMPLER env per kind of episode, reset for each episode of the
request; every episode's output written at the end (``{"episodes": [...]}``)."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path


def run(argv, usage: str, key_of, make_env, episode, describe) -> int:
    """``argv``: ``REQUEST.json OUT.json``. ``key_of(item)`` names the env an episode needs, ``make_env(item,
    request)`` builds it, ``episode(env, item)`` runs one, ``describe(item, output)`` is its progress line."""
    if len(argv) != 2:
        print(usage, file=sys.stderr)
        return 2
    request = json.loads(Path(argv[0]).read_text())
    envs, out = {}, []
    started = time.perf_counter()
    for item in request["episodes"]:
        key = key_of(item)
        if key not in envs:
            envs[key] = make_env(item, request)
        out.append(episode(envs[key], item))
        print(f"{describe(item, out[-1])} ({time.perf_counter() - started:.0f} s)", flush=True)
    Path(argv[1]).write_text(json.dumps(dict(episodes=out), separators=(",", ":")) + "\n")
    for env in envs.values():
        env.close()
    return 0
