"""Benchmarks: scripts that print tables (``reach-icr bench NAME``). No thresholds here."""

from __future__ import annotations

import importlib

#: Benchmark modules; each exposes ``add_parser(subparsers)`` and ``run(args)``.
BENCHMARKS = ("icr", "soundness", "table1", "table2", "plan", "db", "objects", "contact", "clearance")


def add_bench_parsers(subparsers) -> None:
    """Register every benchmark module that exposes ``add_parser(subparsers)``."""
    for name in BENCHMARKS:
        importlib.import_module(f"{__name__}.{name}").add_parser(subparsers)
