"""``dualarm bench plant|controllers|batch|loop|stability|oscillation|figures [--json]``: each target is ``dualarm.benchmarks.<target>.measure() -> dict``.

Hot paths are measured here and printed, never asserted in tests.
"""

from __future__ import annotations

import argparse
import importlib
import json


def cli_bench(args: argparse.Namespace) -> int:
    """Run ``measure()`` of the chosen target; print one JSON line with ``--json``, else ``key: value`` lines."""
    result = importlib.import_module(f"{__name__}.{args.target}").measure()
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key}: {value}")
    return 0
