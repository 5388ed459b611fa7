"""Command-line switches for the PhysX 4.1 emulations that are measured but not yet the benchmark's physics.

    parser = argparse.ArgumentParser(); add_flags(parser); args = parser.parse_args(); apply(args)

``--finger-torsion``: SIMPLER's torsional friction at the fingers (``ood_bench/sim/torsion.py``, fix 7);
``--slide-friction``: PhysX 4.1's friction across a slide on the table (``ood_bench/sim/slide_friction.py``, fix 8).
Each sets its module switch before an env is built.
"""

from __future__ import annotations


def add_flags(parser) -> None:
    parser.add_argument("--finger-torsion", action="store_true",
                        help="with SIMPLER's torsional friction at the fingers (docs: fidelity page, fix 7)")
    parser.add_argument("--slide-friction", action="store_true",
                        help="with PhysX 4.1's friction across a slide on the table (docs: fidelity page, fix 8)")


def apply(args) -> None:
    if args.finger_torsion:
        from ood_bench.sim import robot

        robot.FINGER_TORSION = True
    if args.slide_friction:
        from ood_bench.sim import env

        env.SLIDE_FRICTION = True
