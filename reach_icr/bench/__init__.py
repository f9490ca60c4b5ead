"""Benchmarks: scripts that print tables (``reach-icr bench NAME``). No thresholds here."""

from __future__ import annotations

import importlib


def add_bench_parsers(subparsers) -> None:
    """Register every benchmark module that exposes ``add_parser(subparsers)``."""
    for name in ("icr", "soundness", "table1", "table2", "plan", "db"):
        try:
            mod = importlib.import_module(f"{__name__}.{name}")
        except ImportError:  # a benchmark whose feature is not built yet
            continue
        if hasattr(mod, "add_parser"):
            mod.add_parser(subparsers)
