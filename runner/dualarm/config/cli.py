"""``dualarm validate``, ``dualarm show`` and ``dualarm schema``."""

from __future__ import annotations

import json
import sys
from typing import Any

import yaml

from .checks import load_experiment
from .loading import SafeDumper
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


def cli_show(args: Any) -> int:
    """``dualarm show FILE [--set K=V ...]``: print the resolved experiment (the files it extends merged, the
    overrides applied, every default filled in; what ``dualarm run`` writes as config.yaml) as YAML, or every
    error (exit 2)."""
    try:
        config = load_experiment(args.file, args.overrides or [])
    except ConfigError as exc:
        print("\n".join(exc.errors), file=sys.stderr)
        return EXIT_BAD_INPUT
    print(yaml.dump(config.model_dump(mode="json"), Dumper=_ShowDumper, sort_keys=False, allow_unicode=True,
                    width=110), end="")
    return EXIT_OK


class _ShowDumper(SafeDumper):
    """Safe YAML with lists of numbers or strings (and lists of those) on one line: ``[1.0, 0.8, 0.6]``."""

    def represent_list(self, data: list) -> yaml.Node:
        flat = all(not isinstance(x, (dict, list)) or (isinstance(x, list) and
                                                       all(not isinstance(y, (dict, list)) for y in x)) for x in data)
        return self.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flat and bool(data))


_ShowDumper.add_representer(list, _ShowDumper.represent_list)
