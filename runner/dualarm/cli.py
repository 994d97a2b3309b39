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
import re
import signal
import sys
from importlib import metadata
from pathlib import Path
from typing import NoReturn, Sequence

from dualarm.suggest import did_you_mean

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
    "validate": ("dualarm.config", "check experiment files without running them"),
    "show": ("dualarm.config", "print an experiment as it would run: the files it extends merged, --set applied, "
                               "every default filled in (YAML)"),
    "schema": ("dualarm.config", "print the JSON Schema of experiment files"),
    "report": ("dualarm.report", "redraw a report from saved results (no simulation)"),
    "batch": ("dualarm.batch", "run many experiments: sweeps, Monte Carlo seeds, in parallel"),
    "stability": ("dualarm.stability", "predict each controller's stability: spectral radius, largest period and gain"),
    "runs": ("dualarm.run_history", "list the runs kept under a folder (default reports), newest first"),
}


#: What ``dualarm --help`` says before the list of commands.
DESCRIPTION = """Simulate two planar robot arms carrying one object and compare controllers on it: the plant is
an FMI 2.0 FMU, the controllers (FTSMC, NN-FTSMC, your own) are Python, and each experiment is
a YAML file. Run one, sweep many, and get tables, plots and a report."""
#: What it says after.
EPILOG = """examples:
  dualarm run experiments/paper_table1.yaml          the paper's Table 1, into reports/paper_table1/
  dualarm run mine.yaml --set timing.duration=0.5    one key changed for this run
  dualarm show mine.yaml                             the experiment as it would run, as YAML
  dualarm batch experiments/sweep_uncertainty.yaml   a sweep, in parallel, resumable

'dualarm COMMAND --help' describes a command. Exit codes: 0 ok, 1 a run failed, 2 bad input (nothing
written), 130 after Ctrl-C, 143 after SIGTERM."""
FILE_HELP = "an experiment file (YAML; see experiments/)"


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
                   help="change one key of the file for this command: a dotted path (controllers.nn_ftsmc.K2, "
                        "sweep.grid.uncertainty.mass_factor) and a YAML value ([1, 2], 1.0e-3, null); repeatable")


class _Parser(argparse.ArgumentParser):
    """argparse with "did you mean" for a mistyped command or choice (exit 2, as argparse does)."""

    def error(self, message: str) -> NoReturn:
        invalid = re.search(r"invalid choice: '(.*?)' \(choose from (.*)\)$", message)
        if invalid:
            message += did_you_mean(invalid.group(1), re.findall(r"'([^']*)'", invalid.group(2)))
        super().error(message)


def _version() -> str:
    try:
        return metadata.version("dualarm")
    except metadata.PackageNotFoundError:   # run from a source tree that is not installed
        return "unknown (not installed)"


def _add_quiet_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true",
                   help="no progress on stderr (by default: a bar on a terminal, one line per stage elsewhere)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = _Parser(prog="dualarm", description=DESCRIPTION, epilog=EPILOG,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"dualarm {_version()}",
                        help="print the version and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", title="commands")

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
                        "folders: all, or a comma-separated list of linux64, win64, darwin64 (with --fmi 3: "
                        "x86_64-linux, aarch64-linux, x86_64-windows, x86_64-darwin, aarch64-darwin) (default: "
                        "this machine's only, by its C compiler)")
    p.add_argument("--fmi", type=int, choices=[2, 3], default=2,
                   help="FMI version: 2 (2.0, the default) or 3 (3.0, native backend); both with co-simulation "
                        "and model exchange")

    p = add("bench")
    p.add_argument("target", choices=["plant", "controllers", "batch", "loop", "stability", "oscillation"],
                   help="what to measure: plant (the FMU's step), controllers, batch (parallel speed-up), loop "
                        "(closed-loop speed), stability (the predictor against simulation), oscillation (the "
                        "torque check on its labelled set)")
    p.add_argument("--json", action="store_true", help="print one JSON line")

    p = add("run")
    p.add_argument("file", type=Path, help=FILE_HELP + " without a sweep block")
    p.add_argument("--out", type=Path, help="output directory (default: reports/<name>)")
    _add_set_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON line with paths and metrics")
    _add_quiet_option(p)

    p = add("validate")
    p.add_argument("files", type=Path, nargs="+", metavar="FILE", help="experiment files (YAML)")
    _add_set_option(p)

    p = add("show")
    p.add_argument("file", type=Path, help=FILE_HELP)
    _add_set_option(p)

    add("schema")

    p = add("report")
    p.add_argument("dir", type=Path, help="a run directory written by 'dualarm run'")
    _add_quiet_option(p)

    p = add("batch")
    p.add_argument("files", type=Path, nargs="+", metavar="FILE",
                   help="experiment files (YAML), each with or without a sweep block")
    p.add_argument("--out", type=Path, help="output directory (default: reports/batch)")
    p.add_argument("--jobs", type=int, help="worker processes (default: all cores)")
    _add_set_option(p)
    p.add_argument("--force", action="store_true", help="re-run finished runs")
    p.add_argument("--yes", action="store_true",
                   help="start a batch of more runs than the confirmation threshold (README: Limits)")
    p.add_argument("--dry-run", action="store_true", help="list the runs without running them")
    p.add_argument("--executor", choices=["process", "dask"], default="process",
                   help="where runs execute: process (worker processes on this machine, the default) or dask "
                        "(a Dask cluster, with --scheduler)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address (tcp://HOST:8786), with "
                                                          "--executor dask")
    p.add_argument("--json", action="store_true", help="print one JSON line with the counts")
    _add_quiet_option(p)

    p = add("stability")
    p.add_argument("file", type=Path, help=FILE_HELP)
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
