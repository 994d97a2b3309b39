"""``dualarm bench figures``: the CPU time of drawing a run's report figures, per figure.

Each pass is one fresh Python process (as a worker of ``dualarm run`` starts cold) that reads a run folder
(:func:`dualarm.report.load_run`), imports matplotlib (``import_s``), then draws and saves every plot the
folder supports in drawing order, grouped as ``dualarm run`` draws them (:func:`dualarm.plots.plot_groups`,
:func:`dualarm.plots.drawn_plots`: each figure built and its PNG encoded, :func:`dualarm.plots.save_png`) and
the GIF (:func:`dualarm.animation.write_animation`) into a temporary folder, timing each with the process's
CPU time (``time.process_time``: less stretched by other processes than wall time, not immune to a busy machine;
compare versions measured at the same time, alternating). The figures are the median
over ``repeats`` passes; ``bytes`` are the files' sizes, the 1-minute load average is given before and after.

Without a run folder, ``experiments/paper_table1.yaml`` (the main job) is run into a temporary folder first
(its simulation not timed). ``python -m dualarm.benchmarks.figures [RUN_DIR] [--repeats N] [--keep DIR]``
does the same, ``--keep`` writing the figures into DIR to look at.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

PAPER_TABLE1 = Path(__file__).resolve().parents[3] / "experiments" / "paper_table1.yaml"


def one_pass(run_dir: Path, out_dir: Path) -> dict[str, Any]:
    """Draw every figure of ``run_dir`` into ``out_dir`` in this process: {"cpu_s": {stem: s}, "bytes": {...}}."""
    from dualarm.report import RunRecord, load_run, plant_params

    record: RunRecord = load_run(run_dir)
    ctrl = record.metrics["controllers"]
    start = time.process_time()
    import matplotlib.figure  # noqa: F401  (the import is timed on its own)
    from dualarm.animation import write_animation
    from dualarm.plots import PlotData, drawn_plots, planned_plots, plot_groups, save_png

    cpu = {"import_s": time.process_time() - start}
    data = PlotData(experiment=str(record.config.get("name", run_dir.name)), runs=record.runs,
                    diverged={n: float(ctrl[n]["t_end"]) for n in record.runs if ctrl[n]["status"] != "ok"},
                    paper=record.paper)
    sizes = {}
    for group in plot_groups(data, planned_plots(data)):   # as dualarm run's tasks draw them
        plots = drawn_plots(data, group)
        for stem in group:
            start = time.process_time()
            path = save_png(next(plots)[1], out_dir / f"{stem}.png")
            cpu[stem] = time.process_time() - start
            sizes[stem] = path.stat().st_size
    start = time.process_time()
    gif = write_animation(record.runs, plant_params(record), out_dir / "animation.gif", title=data.experiment)
    cpu["animation"] = time.process_time() - start
    sizes["animation"] = gif.stat().st_size
    return {"cpu_s": cpu, "bytes": sizes}


def _fresh_pass(run_dir: Path, out_dir: Path) -> dict[str, Any]:
    code = ("import json, sys; from pathlib import Path; from dualarm.benchmarks.figures import one_pass; "
            "print(json.dumps(one_pass(Path(sys.argv[1]), Path(sys.argv[2]))))")
    done = subprocess.run([sys.executable, "-c", code, str(run_dir), str(out_dir)], check=True,
                          capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _run_paper_table1(out: Path) -> Path:
    from dualarm.api import run

    run(PAPER_TABLE1, out)
    return out


def measure(run_dir: Path | None = None, repeats: int = 3, keep: Path | None = None) -> dict[str, Any]:
    """Per-figure CPU seconds (median of ``repeats`` fresh processes) of the run folder ``run_dir`` (default:
    a fresh run of experiments/paper_table1.yaml).

    Returns
    -------
    dict
        ``{"cpu_s": {"import_s", <stem>..., "animation"}, "plots_cpu_s", "total_cpu_s", "bytes": {<stem>...,
        "animation"}, "repeats", "load_average_1min": {"before", "after"}}``; ``plots_cpu_s`` is the PNGs'
        sum with the import, ``total_cpu_s`` that and the GIF.

    Raises
    ------
    ValueError
        If ``repeats`` < 1.
    """
    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    with tempfile.TemporaryDirectory(prefix="dualarm-bench-figures-") as tmp:
        if run_dir is None:
            run_dir = _run_paper_table1(Path(tmp) / "run")
        load_before = os.getloadavg()[0]
        passes = []
        for k in range(repeats):
            out = keep if keep is not None and k == 0 else Path(tmp) / f"pass{k}"
            out.mkdir(parents=True, exist_ok=True)
            passes.append(_fresh_pass(Path(run_dir), out))
        load_after = os.getloadavg()[0]
    cpu = {key: round(statistics.median(p["cpu_s"][key] for p in passes), 3) for key in passes[0]["cpu_s"]}
    plots = sum(v for k, v in cpu.items() if k != "animation")
    return {"cpu_s": cpu, "plots_cpu_s": round(plots, 3), "total_cpu_s": round(plots + cpu["animation"], 3),
            "bytes": passes[0]["bytes"], "repeats": repeats,
            "load_average_1min": {"before": load_before, "after": load_after}}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m dualarm.benchmarks.figures", description=__doc__.split("\n")[0])
    parser.add_argument("run_dir", type=Path, nargs="?", help="a run folder (default: run paper_table1.yaml)")
    parser.add_argument("--repeats", type=int, default=3, help="fresh processes (default 3)")
    parser.add_argument("--keep", type=Path, help="write the first pass's figures into this folder")
    args = parser.parse_args(argv)
    result = measure(args.run_dir, args.repeats, args.keep)
    for key, value in result.items():
        print(f"{key}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
