"""``ood-bench table``: the paper's tables from the records on disk."""

from __future__ import annotations

from pathlib import Path

from ..benchmark import paths
from ..benchmark.errors import UsageError


def add_parser(sub) -> None:
    p = sub.add_parser("table", help="print the paper's tables from the records on disk")
    p.add_argument("--results-dir", default=str(paths.results_root()))
    p.add_argument("--format", default="markdown", choices=["markdown", "latex", "csv"])
    p.add_argument("--compare-paper", action="store_true", help="show the paper's published numbers beside ours")
    p.add_argument("--paper", action="store_true", help="print the paper's tables as published (needs no records)")
    p.add_argument("--tables", default="II,III,I", help="comma-separated: II (OOD), III (lift/grasp), I (coke can)")
    p.add_argument("--grasp-metric", default="grasped", choices=["grasped", "consecutive_grasp"])
    p.add_argument("--pair", nargs=2, metavar=("POLICY_A", "POLICY_B"), help="paired difference on the same episodes")
    p.add_argument("--policy", nargs="+", help="only these policies")
    p.set_defaults(func=main)


def main(args) -> int:
    from .. import results
    from ..benchmark.records import load_records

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
    print(results.render_tables(records, fmt=args.format, compare_paper=args.compare_paper, tables=tables,
                                grasp_metric=args.grasp_metric, pair=tuple(args.pair) if args.pair else None))
    return 0
