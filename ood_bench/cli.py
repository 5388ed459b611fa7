"""The ``ood-bench`` command: run, table, report, list, preview, assets, serve.

Bad input (an unknown policy, suite or episode, an argument out of range, a missing asset, a results folder
of another run: any ``OodBenchError``) gives one line on stderr and exit status 2; ``--debug`` shows the
traceback instead. Anything else is a bug: exit status 1.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import paths, protocol, suites
from .errors import OodBenchError, UsageError

EXIT_USAGE = 2
EXIT_BUG = 1


# --------------------------------------------------------------------------------------------------
def _select(args):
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


def _overrides(pairs) -> dict:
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


def cmd_run(args) -> int:
    from . import runner
    from .policies import list_policies

    if not args.policy.startswith("remote://") and args.policy not in list_policies():
        raise UsageError(f"unknown policy {args.policy!r}; known: {', '.join(list_policies())}, or remote://HOST:PORT")
    items, selection = _select(args)
    overrides = _overrides(args.set)
    ray_options = _ray_options(args)
    config = runner.RunConfig(
        policy=args.policy, suite=args.suite, episodes=items, results_root=Path(args.results_dir), run_name=args.run_name,
        selection=selection, workers=args.workers, executor=args.executor, ray_options=ray_options, video=args.video,
        render=args.render, overwrite=args.overwrite, checkpoint=args.checkpoint, policy_overrides=overrides,
        max_steps=args.max_steps, progress=not args.quiet,
    )
    summary = runner.run(config)
    print(f"{summary.folder}: {summary.successes}/{summary.total} successes "
          f"({summary.ran} run now, {summary.already_done} recorded before, {summary.errors} errors) "
          f"in {summary.seconds:.0f} s")
    return 0


def _ray_options(args):
    """The Ray executor's options, or None; a Ray-only flag without ``--executor ray`` is bad input."""
    serving = {"--policy-gpus": args.policy_gpus, "--policy-cpus": args.policy_cpus, "--max-batch": args.max_batch,
               "--max-wait-ms": args.max_wait_ms}
    ray_only = {"--ray-address": args.ray_address, "--cpus-per-env": args.cpus_per_env,
                "--serve-policy": args.serve_policy or None, **serving}
    if args.executor != "ray":
        given = [flag for flag, value in ray_only.items() if value is not None]
        if given:
            raise UsageError(f"{', '.join(given)}: only with --executor ray")
        return None
    given = [flag for flag, value in serving.items() if value is not None]
    if given and not args.serve_policy:
        raise UsageError(f"{', '.join(given)}: only with --serve-policy (the policy actor's resources and batching)")
    from .ray_executor import RayOptions

    defaults = RayOptions()
    return RayOptions(address=args.ray_address, cpus_per_env=args.cpus_per_env or defaults.cpus_per_env,
                      serve_policy=args.serve_policy, policy_gpus=_or(args.policy_gpus, defaults.policy_gpus),
                      policy_cpus=_or(args.policy_cpus, defaults.policy_cpus), max_batch=args.max_batch,
                      max_wait_ms=_or(args.max_wait_ms, defaults.max_wait_ms))


def _or(value, default):
    return default if value is None else value


def cmd_table(args) -> int:
    from . import results
    from .records import load_records

    tables = tuple(t.strip() for t in args.tables.split(","))
    if args.paper:
        print(results.render_paper(fmt=args.format, tables=tables))
        return 0
    records = load_records(Path(args.results_dir))
    if records.empty:
        raise UsageError(f"no records under {args.results_dir}; run `ood-bench run` first "
                         f"(`ood-bench table --paper` prints the paper's tables)")
    if args.policy:
        records = records[records["policy"].isin(args.policy)]
    text = results.render_tables(records, fmt=args.format, compare_paper=args.compare_paper, tables=tables,
                                 grasp_metric=args.grasp_metric, pair=tuple(args.pair) if args.pair else None)
    print(text)
    return 0


def cmd_report(args) -> int:
    from .report import build_report

    report = build_report(Path(args.results_dir), Path(args.out), policies=args.policy,
                          compare_paper=args.compare_paper, grasp_metric=args.grasp_metric)
    print(f"{report.index.resolve()}: {report.episodes} episodes of {report.runs} run(s), "
          f"{len(report.figures)} figures, in {report.seconds:.1f} s")
    if report.missing_frames:
        print(f"{len(report.missing_frames)} episode(s) have no first frame in their run folder (e.g. "
              f"{report.missing_frames[0]}); their tiles say so", file=sys.stderr)
    if args.screenshot:
        from .report.browser import screenshot

        print(screenshot(report.index, Path(args.screenshot)))
    return 0


def cmd_list(args) -> int:
    from .policies import list_policies, load_policy_config
    from .registration import ENV_IDS

    what = args.what
    if what in ("suites", "all"):
        print("suites:")
        groups = suites.suites_file()["groups"]
        targets = {s.name: ", ".join(s.targets) for s in suites.settings()}
        for name in suites.suite_names():
            contents = targets.get(name) or " + ".join(groups[name])
            print(f"  {name:12s} {len(suites.episodes(name)):4d} episodes  {contents}")
    if what in ("policies", "all"):
        print(f"policies (protocol: physics / control frequency, steps per episode; the benchmark's is "
              f"{protocol.default().label()}):")
        for name in list_policies():
            config = load_policy_config(name)
            print(f"  {name:18s} {str(config['display_name']):20s} {protocol.for_policy(config).label()}")
    if what in ("envs", "all"):
        print("env ids (gym.make('ood_bench:<id>')):")
        for name in ENV_IDS:
            print(f"  {name}")
    if what == "episodes":
        items, _ = _select(args)
        for e in items:
            print(f"{e.id}\t{e.prompt}\txy=({e.spec.target.xy[0]:+.4f}, {e.spec.target.xy[1]:+.4f})\t{e.robot_texture}"
                  + (f"\tdistractors: {', '.join(d.object_id for d in e.spec.distractors)}" if e.spec.distractors else ""))
    return 0


def cmd_preview(args) -> int:
    from . import preview

    if args.episode:
        items = [suites.find_episode(args.episode)]
    else:
        items, _ = _select(args)
    frames = preview.first_frames(items, log=(lambda m: print(m, file=sys.stderr)) if len(items) > 1 else None)
    if len(items) == 1:
        out = preview.save_image(Path(args.out or f"{items[0].id.replace('/', '__')}.png"), frames[0])
    else:
        sheet = preview.contact_sheet(frames, [preview.short_label(e.id) for e in items], columns=args.columns,
                                      scale=args.scale)
        out = preview.save_image(Path(args.out or f"{args.suite}_contact_sheet.png"), sheet)
    print(out)
    return 0


def cmd_assets(args) -> int:
    from . import assets

    if args.action == "fetch":
        assets.fetch(mirror=Path(args.mirror) if args.mirror else None)
    elif args.action == "prepare":
        assets.prepare()
    else:
        info = assets.status()
        print(f"cache: {info['cache']}")
        print(f"raw files: {info['files'] - len(info['problems'])}/{info['files']} present and verified")
        for line in info["problems"][:10]:
            print(f"  {line}")
        print(f"prepared YCB objects: {len(info['prepared_ycb'])}")
        if info["problems"]:
            raise UsageError(f"{len(info['problems'])} asset file(s) missing or corrupt; run: {assets.FIX_COMMAND}")
    return 0


def cmd_serve(args) -> int:
    import os

    from .policies import make_policy
    from .policies.client import TOKEN_ENV
    from .policies.server import PolicyServer, serve

    token = args.token or os.environ.get(TOKEN_ENV) or None
    overrides = _overrides(args.set)
    PolicyServer.check_access(args.host, token, args.insecure)  # before the model loads
    with make_policy(args.policy, checkpoint=args.checkpoint, **overrides) as policy:
        server = serve(policy, host=args.host, port=args.port, token=token, insecure=args.insecure,
                       max_batch=args.max_batch, max_wait_ms=args.max_wait_ms,
                       on_ready=lambda server: print(f"serving {args.policy} ({server.about()}) on {server.uri}",
                                                     flush=True))
    print(f"stopped: {server.summary()}", flush=True)
    return 0


# --------------------------------------------------------------------------------------------------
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


positive_int = _number(int, lambda v: v >= 1, "a positive integer")
non_negative_int = _number(int, lambda v: v >= 0, "an integer >= 0")
port_number = _number(int, lambda v: 0 <= v <= 65535, "a port number from 0 to 65535 (0 picks a free port)")
positive_float = _number(float, lambda v: v > 0, "a positive number")
non_negative_float = _number(float, lambda v: v >= 0, "a number >= 0")


def _selection_arguments(p, default_suite: str):
    p.add_argument("--suite", default=default_suite, help=f"suite or group of suites (default {default_suite}; see `ood-bench list`)")
    p.add_argument("--episodes", nargs="+", metavar="ID", help="only these episode ids, e.g. distractor/pear/017")
    p.add_argument("--target", choices=suites.targets(), help="only episodes of this target")
    p.add_argument("--robot-texture", dest="robot_texture", choices=suites.robot_textures(),
                   help="only this robot texture variant")
    p.add_argument("--position", type=non_negative_int, help="only this grid position index (x outer, y inner)")
    p.add_argument("--limit", type=positive_int, help="only the first N selected episodes")


def _batching_arguments(p, server: bool):
    """--max-batch and --max-wait-ms: of `serve` (default 1: no batching), or of `run --serve-policy`'s policy actor
    (default: the number of env actors)."""
    from .policies.batching import DEFAULT_MAX_WAIT_MS

    prefix = "" if server else "Ray, --serve-policy: "
    where = "default 1: one request at a time" if server else "default: the number of env actors"
    p.add_argument("--max-batch", type=positive_int, default=1 if server else None,
                   help=f"{prefix}gather up to N concurrent act requests into one forward pass ({where})")
    p.add_argument("--max-wait-ms", type=non_negative_float, default=DEFAULT_MAX_WAIT_MS if server else None,
                   help=f"{prefix}after the first request, wait at most this long for the other connections' "
                        f"(default {DEFAULT_MAX_WAIT_MS:g} ms)")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="ood-bench", description=__doc__.splitlines()[0])
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    p = sub.add_parser("run", help="roll out a policy on a suite and record every episode")
    p.add_argument("--policy", default="scripted", help="policy name (see `ood-bench list policies`) or remote://HOST:PORT")
    _selection_arguments(p, "ood")
    p.add_argument("--workers", type=positive_int,
                   help="parallel envs: processes here (default 1), or Ray actors (default: the cluster's CPUs)")
    p.add_argument("--video", action="store_true", help="write one mp4 per episode")
    p.add_argument("--render", action="store_true",
                   help="render the camera image at every step even if the policy reads none (the scripted oracle "
                        "runs physics only without it or --video; the outcomes are the same)")
    p.add_argument("--executor", choices=["process", "ray"], default="process",
                   help="where the episodes run: processes on this machine, or Ray actors (one env each)")
    p.add_argument("--ray-address", help="Ray cluster to join (ray start --head ...); default: a local Ray instance")
    p.add_argument("--cpus-per-env", type=positive_float, help="Ray: CPUs each env actor reserves (default 1)")
    p.add_argument("--serve-policy", action="store_true",
                   help="Ray: build the policy once, in an actor that serves every env actor and batches their "
                        "requests, instead of once per env actor")
    p.add_argument("--policy-gpus", type=non_negative_float,
                   help="Ray, --serve-policy: GPUs the policy actor reserves (default 1; 0 for a CPU policy)")
    p.add_argument("--policy-cpus", type=non_negative_float,
                   help="Ray, --serve-policy: CPUs the policy actor reserves (default 1)")
    _batching_arguments(p, server=False)
    p.add_argument("--overwrite", action="store_true", help="discard this run's records and start over")
    p.add_argument("--run-name", help="results folder name (default <policy>__<suite>[__<selection hash>])")
    p.add_argument("--results-dir", default=str(paths.results_root()), help="where run folders go")
    p.add_argument("--checkpoint", help="checkpoint path or hub id overriding the policy config")
    p.add_argument("--set", nargs="+", metavar="KEY=VALUE", help="override policy config values")
    p.add_argument("--max-steps", type=positive_int,
                   help="control steps per episode (default: the policy's protocol, %s)" % protocol.horizon())
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("table", help="print the paper's tables from the records on disk")
    p.add_argument("--results-dir", default=str(paths.results_root()))
    p.add_argument("--format", default="markdown", choices=["markdown", "latex", "csv"])
    p.add_argument("--compare-paper", action="store_true", help="show the paper's published numbers beside ours")
    p.add_argument("--paper", action="store_true", help="print the paper's tables as published (needs no records)")
    p.add_argument("--tables", default="II,III,I", help="comma-separated: II (OOD), III (lift/grasp), I (coke can)")
    p.add_argument("--grasp-metric", default="grasped", choices=["grasped", "consecutive_grasp"])
    p.add_argument("--pair", nargs=2, metavar=("POLICY_A", "POLICY_B"), help="paired difference on the same episodes")
    p.add_argument("--policy", nargs="+", help="only these policies")
    p.set_defaults(func=cmd_table)

    p = sub.add_parser("report", help="write the results as a static HTML page with figures and an episode browser")
    p.add_argument("--results-dir", default=str(paths.results_root()))
    p.add_argument("--out", default="report", help="folder of the page (default ./report; open its index.html)")
    p.add_argument("--policy", nargs="+", help="only these policies")
    p.add_argument("--compare-paper", action="store_true", help="show the paper's published numbers beside ours")
    p.add_argument("--grasp-metric", default="grasped", choices=["grasped", "consecutive_grasp"])
    p.add_argument("--screenshot", metavar="PNG", help="also save a screenshot of the page (needs Chromium)")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("list", help="list suites, policies, env ids or a suite's episodes")
    p.add_argument("what", nargs="?", default="all", choices=["all", "suites", "policies", "envs", "episodes"])
    _selection_arguments(p, "ood")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("preview", help="render the first frame of an episode, or a contact sheet of a selection")
    p.add_argument("episode", nargs="?", help="episode id, e.g. single/pear/004")
    _selection_arguments(p, "ood")
    p.add_argument("--out", help="image path (.png or .jpg)")
    p.add_argument("--columns", type=positive_int, default=9, help="contact sheet columns")
    p.add_argument("--scale", type=positive_float, default=0.25, help="contact sheet tile scale")
    p.set_defaults(func=cmd_preview)

    p = sub.add_parser("assets", help="fetch, prepare or check the upstream assets")
    p.add_argument("action", choices=["fetch", "prepare", "status"])
    p.add_argument("--mirror", help=f"copy from this local mirror instead of downloading (or ${paths.ENV_MIRROR})")
    p.set_defaults(func=cmd_assets)

    p = sub.add_parser("serve", help="serve a policy over the network for `run --policy remote://HOST:PORT`")
    p.add_argument("--policy", required=True)
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (0.0.0.0 for all interfaces)")
    p.add_argument("--port", type=port_number, default=8765)
    p.add_argument("--checkpoint")
    p.add_argument("--set", nargs="+", metavar="KEY=VALUE")
    p.add_argument("--token", help="shared token clients must send (default $OOD_BENCH_TOKEN; needed off loopback)")
    p.add_argument("--insecure", action="store_true", help="serve off loopback without a token")
    _batching_arguments(p, server=True)
    p.set_defaults(func=cmd_serve)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("ood-bench: interrupted; recorded episodes are kept (rerun the same command to resume)", file=sys.stderr)
        return 130
    except Exception as err:  # noqa: BLE001
        if args.debug:
            raise
        known = isinstance(err, OodBenchError)
        message = " ".join(str(err).split()) or type(err).__name__
        if not known:
            message = f"{type(err).__name__}: {message} (a bug: rerun with --debug for the traceback)"
        print(f"ood-bench: error: {message}", file=sys.stderr)
        return EXIT_USAGE if known else EXIT_BUG


if __name__ == "__main__":
    sys.exit(main())
