"""``ood-bench run``: roll out a policy on a suite's episodes and record every one."""

from __future__ import annotations

from pathlib import Path

from ..benchmark import paths, protocol
from ..benchmark.errors import UsageError
from .common import (
    add_batching_arguments,
    add_selection_arguments,
    non_negative_float,
    parse_overrides,
    positive_float,
    positive_int,
    select_episodes,
)


def add_parser(sub) -> None:
    p = sub.add_parser("run", help="roll out a policy on a suite and record every episode")
    p.add_argument("--policy", default="scripted",
                   help="policy name (see `ood-bench list policies`), a policy class of your own (path/to/file.py:Class "
                        "or module:Class: an ood_bench Policy or a SimplerEnv-style inference class), or "
                        "remote://HOST:PORT")
    p.add_argument("--name", help="the name a policy class's records and tables carry (default: the class's `name`, "
                                  "else its class name)")
    add_selection_arguments(p, "ood")
    p.add_argument("--workers", type=positive_int,
                   help="parallel envs: processes here (default: one per core for a policy that reads no image or "
                        "is served with remote://, else 1), or Ray actors (default: the cluster's CPUs)")
    p.add_argument("--video", action="store_true", help="write one mp4 per episode")
    p.add_argument("--render", action="store_true",
                   help="render the camera image at every step even if the policy reads none (the scripted oracle "
                        "runs physics only without it or --video; the outcomes are the same)")
    _ray_arguments(p)
    p.add_argument("--overwrite", action="store_true", help="discard this run's records and start over")
    p.add_argument("--run-name", help="results folder name (default <policy>__<suite>[__<selection hash>])")
    p.add_argument("--results-dir", default=str(paths.results_root()), help="where run folders go")
    p.add_argument("--checkpoint", help="checkpoint path or hub id overriding the policy config")
    p.add_argument("--set", nargs="+", metavar="KEY=VALUE", help="override policy config values")
    p.add_argument("--max-steps", type=positive_int,
                   help="control steps per episode, for the env and the policy alike "
                        "(default: the policy's protocol, %s)" % protocol.horizon())
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


def _ray_arguments(p) -> None:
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
    add_batching_arguments(p, server=False)


def main(args) -> int:
    from ..policies import list_policies
    from ..policies.user_class import is_class_spec
    from ..run import runner

    if not args.policy.startswith("remote://") and not is_class_spec(args.policy) and args.policy not in list_policies():
        raise UsageError(f"unknown policy {args.policy!r}; known: {', '.join(list_policies())}, a class "
                         f"(path/to/file.py:Class or module:Class), or remote://HOST:PORT")
    items, selection = select_episodes(args)
    config = runner.RunConfig(
        policy=args.policy, suite=args.suite, episodes=items, results_root=Path(args.results_dir),
        run_name=args.run_name, selection=selection, executor=args.executor,
        workers=args.workers or runner.AUTO_WORKERS,  # without --workers: one a core where that costs no model
        ray_options=_ray_options(args), video=args.video, render=args.render, overwrite=args.overwrite,
        checkpoint=args.checkpoint, policy_overrides=parse_overrides(args.set), max_steps=args.max_steps,
        progress=not args.quiet, policy_name=args.name,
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
    from ..run.ray_actors import RayOptions

    defaults = RayOptions()
    return RayOptions(address=args.ray_address, cpus_per_env=args.cpus_per_env or defaults.cpus_per_env,
                      serve_policy=args.serve_policy, policy_gpus=_or(args.policy_gpus, defaults.policy_gpus),
                      policy_cpus=_or(args.policy_cpus, defaults.policy_cpus), max_batch=args.max_batch,
                      max_wait_ms=_or(args.max_wait_ms, defaults.max_wait_ms))


def _or(value, default):
    return default if value is None else value
