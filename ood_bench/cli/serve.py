"""``ood-bench serve``: serve a policy over the network for ``run --policy remote://HOST:PORT``."""

from __future__ import annotations

from .common import add_batching_arguments, parse_overrides, port_number


def add_parser(sub) -> None:
    p = sub.add_parser("serve", help="serve a policy over the network for `run --policy remote://HOST:PORT`")
    p.add_argument("--policy", required=True,
                   help="policy name, or a policy class of your own (path/to/file.py:Class or module:Class)")
    p.add_argument("--name", help="the name a served policy class's runs carry (default: the class's own)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (0.0.0.0 for all interfaces)")
    p.add_argument("--port", type=port_number, default=8765)
    p.add_argument("--checkpoint")
    p.add_argument("--set", nargs="+", metavar="KEY=VALUE")
    p.add_argument("--token", help="shared token clients must send (default $OOD_BENCH_TOKEN; needed off loopback)")
    p.add_argument("--insecure", action="store_true", help="serve off loopback without a token")
    add_batching_arguments(p, server=True)
    p.set_defaults(func=main)


def main(args) -> int:
    import os

    from ..policies import make_policy
    from ..policies.serving.client import TOKEN_ENV
    from ..policies.serving.server import PolicyServer, serve

    token = args.token or os.environ.get(TOKEN_ENV) or None
    PolicyServer.check_access(args.host, token, args.insecure)  # before the model loads
    with make_policy(args.policy, checkpoint=args.checkpoint, policy_name=args.name,
                     **parse_overrides(args.set)) as policy:
        name = policy.config.get("name", args.policy)
        server = serve(policy, host=args.host, port=args.port, token=token, insecure=args.insecure,
                       max_batch=args.max_batch, max_wait_ms=args.max_wait_ms,
                       on_ready=lambda server: print(f"serving {name} ({server.about()}) on {server.uri}", flush=True))
    print(f"stopped: {server.summary()}", flush=True)
    return 0
