"""What the commands share: the parser that reports a bad argument in one line, argument types, the episode
selection and ``--set KEY=VALUE`` overrides."""

from __future__ import annotations

import argparse

from ..benchmark import suites
from ..benchmark.errors import UsageError

EXIT_USAGE = 2
EXIT_BUG = 1


class Parser(argparse.ArgumentParser):
    """argparse, with a bad argument reported as one line and exit status 2 (no usage dump)."""

    def error(self, message):
        self.exit(EXIT_USAGE, f"ood-bench: error: {self.prog}: {' '.join(message.split())} (see --help)\n")


def _number(kind: type, accepts, what: str):
    """An argparse type: ``kind(text)`` (int or float) that ``accepts(value)``, else "expected WHAT"."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not accepts(value):  # NaN is refused too
            raise argparse.ArgumentTypeError(f"expected {what}, got {value}")
        return value

    return parse


number = _number(float, lambda v: v == v, "a number")
positive_int = _number(int, lambda v: v >= 1, "a positive integer")
non_negative_int = _number(int, lambda v: v >= 0, "an integer >= 0")
port_number = _number(int, lambda v: 0 <= v <= 65535, "a port number from 0 to 65535 (0 picks a free port)")
positive_float = _number(float, lambda v: v > 0, "a positive number")
non_negative_float = _number(float, lambda v: v >= 0, "a number >= 0")


def add_selection_arguments(p, default_suite: str):
    p.add_argument("--suite", default=default_suite,
                   help=f"suite or group of suites (default {default_suite}; see `ood-bench list`)")
    p.add_argument("--episodes", nargs="+", metavar="ID", help="only these episode ids, e.g. distractor/pear/017")
    p.add_argument("--target", choices=suites.targets(), help="only episodes of this target")
    p.add_argument("--robot-texture", dest="robot_texture", choices=suites.robot_textures(),
                   help="only this robot texture variant")
    p.add_argument("--position", type=non_negative_int, help="only this grid position index (x outer, y inner)")
    p.add_argument("--limit", type=positive_int, help="only the first N selected episodes")


def select_episodes(args):
    """The episodes the selection arguments choose, and the selection as the run's identity records it."""
    items = suites.episodes(args.suite)
    selection = {}
    if args.episodes:
        items = [suites.find_episode(e) for e in args.episodes]
        selection["episodes"] = list(args.episodes)
    for key in ("target", "robot_texture", "position", "limit"):
        value = getattr(args, key, None)
        if value is not None:
            selection[key] = value
    items = suites.filter_episodes(items, target=args.target, robot_texture=args.robot_texture,
                                   position=args.position, limit=args.limit)
    if not items:
        raise UsageError("the selection has no episodes")
    return items, selection


def parse_overrides(pairs) -> dict:
    """``--set KEY=VALUE ...`` as a dict, each value read as YAML."""
    import yaml

    out = {}
    for pair in pairs or []:
        if "=" not in pair:
            raise UsageError(f"--set expects KEY=VALUE, got {pair!r}")
        key, value = pair.split("=", 1)
        try:
            out[key] = yaml.safe_load(value)
        except yaml.YAMLError:
            raise UsageError(f"--set {key}: {value!r} is not a YAML value") from None
    return out


def add_batching_arguments(p, server: bool):
    """--max-batch and --max-wait-ms: of `serve` (default 1: no batching), or of `run --serve-policy`'s policy actor
    (default: the number of env actors)."""
    from ..policies.batching import DEFAULT_MAX_WAIT_MS

    prefix = "" if server else "Ray, --serve-policy: "
    where = "default 1: one request at a time" if server else "default: the number of env actors"
    p.add_argument("--max-batch", type=positive_int, default=1 if server else None,
                   help=f"{prefix}gather up to N concurrent act requests into one forward pass ({where})")
    p.add_argument("--max-wait-ms", type=non_negative_float, default=DEFAULT_MAX_WAIT_MS if server else None,
                   help=f"{prefix}after the first request, wait at most this long for the other connections' "
                        f"(default {DEFAULT_MAX_WAIT_MS:g} ms)")
