"""``ood-bench report``: the results as a static HTML page with figures and an episode browser."""

from __future__ import annotations

import sys
from pathlib import Path

from ..benchmark import paths


def add_parser(sub) -> None:
    p = sub.add_parser("report", help="write the results as a static HTML page with figures and an episode browser")
    p.add_argument("--results-dir", default=str(paths.results_root()))
    p.add_argument("--out", default="report", help="folder of the page (default ./report; open its index.html)")
    p.add_argument("--policy", nargs="+", help="only these policies")
    p.add_argument("--compare-paper", action="store_true", help="show the paper's published numbers beside ours")
    p.add_argument("--grasp-metric", default="grasped", choices=["grasped", "consecutive_grasp"])
    p.add_argument("--probe", nargs="+", default=(), metavar="DIR",
                   help="also show these depth-probe results (`ood-bench probe depth --out DIR`; folders with a "
                        "probe.json under --results-dir are shown anyway)")
    p.add_argument("--screenshot", metavar="PNG", help="also save a screenshot of the page (needs Chromium)")
    p.set_defaults(func=main)


def main(args) -> int:
    from ..report import build_report

    report = build_report(Path(args.results_dir), Path(args.out), policies=args.policy,
                          compare_paper=args.compare_paper, grasp_metric=args.grasp_metric, probes=args.probe)
    print(f"{report.index.resolve()}: {report.episodes} episodes of {report.runs} run(s), "
          f"{len(report.figures)} figures, in {report.seconds:.1f} s")
    if report.missing_frames:
        print(f"{len(report.missing_frames)} episode(s) have no first frame in their run folder (e.g. "
              f"{report.missing_frames[0]}); their tiles say so", file=sys.stderr)
    if args.screenshot:
        from ..report.browser import screenshot

        print(screenshot(report.index, Path(args.screenshot)))
    return 0
