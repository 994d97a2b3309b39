"""The ``dualarm`` command line: one subcommand per job, each handled by the module that owns it.

Exit codes: 0 ok, 1 a run failed (diverged, FMU error), 2 bad input (config or usage) or an environment
that refuses (a read-only or full disk, no inodes, no permission, a name too long, a cache path that
is a file: one line naming the path, :func:`environment_error`; every writer has removed its
temporaries and locks by then), 130 after Ctrl-C, 143 after SIGTERM (which stops a command the way
Ctrl-C does: temporary files removed, a batch's summary of what finished written).
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
from pathlib import Path
from typing import Sequence

from dualarm.files import NotOursError

EXIT_OK, EXIT_RUN_FAILED, EXIT_BAD_INPUT = 0, 1, 2
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143   # 128 + SIGINT, 128 + SIGTERM


class Terminated(KeyboardInterrupt):
    """Raised in the main thread on SIGTERM, so that it unwinds like Ctrl-C's KeyboardInterrupt."""


_stops: list[int] = []   # the signals received by this command


def _stop(signum: int, frame: object) -> None:
    _stops.append(signum)
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def raise_if_stopped() -> None:
    """Raise the Ctrl-C or SIGTERM this command received again.

    For the code that turns exceptions into recorded failures: the interrupt may have been raised
    inside code that reports it as an error of its own (the FMU's slave runs Python inside the FMU
    call, and an interrupt there comes back as an FMU error).
    """
    if _stops:
        raise Terminated() if _stops[-1] == signal.SIGTERM else KeyboardInterrupt()

# subcommand -> (module that handles it, one-line help)
_COMMANDS = {
    "build-fmu": ("dualarm_fmu.build", "build the DualArmPlant FMU (only if its sources changed)"),
    "bench": ("dualarm.benchmarks", "print benchmark figures"),
    "run": ("dualarm.experiment", "run one experiment file and write its report"),
    "validate": ("dualarm.config", "check an experiment file without running it"),
    "schema": ("dualarm.config", "print the JSON Schema of experiment files"),
    "report": ("dualarm.report", "redraw a report from saved results (no simulation)"),
    "batch": ("dualarm.batch", "run many experiments: sweeps, Monte Carlo seeds, in parallel"),
    "stability": ("dualarm.stability", "predict each controller's stability: spectral radius, largest period and gain"),
    "runs": ("dualarm.run_history", "list the runs kept under a folder (default reports), newest first"),
}


def environment_error(command: str, exc: OSError) -> str:
    """The one line printed for an error of the file system, naming ``$DUALARM_CACHE_DIR`` when the path is
    in the cache (a cache folder that is a file, unwritable or full)."""
    from dualarm.files import describe_os_error
    from dualarm_fmu.native_build import cache_dir

    line = f"dualarm {command}: {describe_os_error(exc)}"
    cache = cache_dir()
    if any(p is not None and (Path(p) == cache or cache in Path(p).parents) for p in (exc.filename, exc.filename2)):
        line += (f"; {cache} is dualarm's cache folder: set DUALARM_CACHE_DIR to a writable folder of yours "
                 "(or free space there)")
    return line


def build_environment_error(command: str, exc: RuntimeError) -> str | None:
    """The one line for a build (the FMU's, the model library's) that failed because the file system
    refused (the compiler's output says so: a full or read-only cache), or None for any other error."""
    from dualarm.files import environment_line
    from dualarm_fmu.build import FMUBuildError
    from dualarm_fmu.native_build import NativeBuildError, cache_dir

    found = environment_line(str(exc)) if isinstance(exc, (FMUBuildError, NativeBuildError)) else None
    if found is None:
        return None
    return (f"dualarm {command}: the build in {cache_dir()} failed: {found}; set DUALARM_CACHE_DIR to a writable "
            "folder of yours with free space (or free space there)")


def _add_set_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key by dotted path (value parsed as a YAML scalar); repeatable")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = argparse.ArgumentParser(prog="dualarm", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(name: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=_COMMANDS[name][1], description=_COMMANDS[name][1])

    p = add("build-fmu")
    p.add_argument("--out", type=Path, help="FMU path (default: DualArmPlant-<backend>.fmu in the per-user cache, "
                   "$DUALARM_CACHE_DIR or ~/.cache/dualarm/fmu)")
    p.add_argument("--force", action="store_true", help="rebuild even if the sources did not change")
    p.add_argument("--backend", choices=["native", "python"],
                   help="native (C, the default when a C compiler exists) or python (pythonfmu)")
    p.add_argument("--platforms", metavar="all|LIST",
                   help="cross-build the native FMU with zig (pip install 'dualarm[cross]') for these binaries/ "
                        "folders: all, or a comma-separated list of linux64, win64, darwin64 (default: this "
                        "machine's only, by its C compiler)")

    p = add("bench")
    p.add_argument("target", choices=["plant", "controllers", "batch", "loop", "stability", "oscillation"])
    p.add_argument("--json", action="store_true", help="print one JSON line")

    p = add("run")
    p.add_argument("file", type=Path)
    p.add_argument("--out", type=Path, help="output directory (default: reports/<name>)")
    _add_set_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON line with paths and metrics")

    p = add("validate")
    p.add_argument("files", type=Path, nargs="+")
    _add_set_option(p)

    add("schema")

    p = add("report")
    p.add_argument("dir", type=Path, help="a run directory written by 'dualarm run'")

    p = add("batch")
    p.add_argument("files", type=Path, nargs="+")
    p.add_argument("--out", type=Path, help="output directory (default: reports/batch)")
    p.add_argument("--jobs", type=int, help="worker processes (default: all cores)")
    _add_set_option(p)
    p.add_argument("--force", action="store_true", help="re-run finished runs")
    p.add_argument("--yes", action="store_true",
                   help="start a batch of more runs than the confirmation threshold (README: Limits)")
    p.add_argument("--dry-run", action="store_true", help="list the runs without running them")
    p.add_argument("--executor", choices=["process", "dask"], default="process")
    p.add_argument("--scheduler", help="Dask scheduler address, with --executor dask")
    p.add_argument("--json", action="store_true", help="print one JSON line with the counts")

    p = add("stability")
    p.add_argument("file", type=Path)
    _add_set_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON line {controllers: {NAME: {...}}}")

    p = add("runs")
    p.add_argument("dir", type=Path, nargs="?", default=Path("reports"), metavar="DIR",
                   help="folder to search: run folders, their history/, batch folders (default: reports)")
    p.add_argument("--json", action="store_true", help='print one JSON line {"runs": [{path, name, time, settings, '
                                                       'run_key, overrides, status, latest, rmse}]}')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Parse arguments and hand them to the subcommand's module (``cli_<command>(args) -> int``)."""
    args = build_parser().parse_args(argv)
    module = importlib.import_module(_COMMANDS[args.command][0])
    handler = getattr(module, "cli_" + args.command.replace("-", "_"))
    _stops.clear()
    previous = {sig: signal.signal(sig, _stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        return handler(args)
    except OSError as exc:          # the environment refused (disk, permissions, names): no traceback
        print(environment_error(args.command, exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except NotOursError as exc:     # a write would go through a link or over a file of the user's
        print(f"dualarm {args.command}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except RuntimeError as exc:     # the FMU or the model library could not be built where it had to
        line = build_environment_error(args.command, exc)
        if line is None:
            raise
        print(line, file=sys.stderr)
        return EXIT_BAD_INPUT
    except Terminated:
        print("terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
