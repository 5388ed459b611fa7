"""How far ood-bench departs from SIMPLER's own env, measured: replays of SIMPLER's recordings, probes and frames.

These are investigation tools beside the benchmark, not part of the ``ood_bench`` package: they read SIMPLER's
recorded data from ``tests/data`` and run from a checkout (``python -m fidelity.<module>``). The docs' fidelity
page lists what each one measures and the figures it gives.
"""
