"""``dualarm validate`` and ``dualarm schema``."""

from __future__ import annotations

import json
import sys
from typing import Any

from .checks import load_experiment
from .messages import ConfigError
from .schema import json_schema

EXIT_OK, EXIT_BAD_INPUT = 0, 2


def cli_validate(args: Any) -> int:
    """``dualarm validate FILE... [--set K=V ...]``: print ``FILE: ok`` or every error; exit 2 if any."""
    status = EXIT_OK
    for path in args.files:
        try:
            load_experiment(path, getattr(args, "overrides", []) or [])
        except ConfigError as exc:
            print("\n".join(exc.errors), file=sys.stderr)
            status = EXIT_BAD_INPUT
        else:
            print(f"{path}: ok")
    return status


def cli_schema(args: Any) -> int:
    """``dualarm schema``: print the JSON Schema of experiment files."""
    print(json.dumps(json_schema(), indent=2))
    return EXIT_OK
