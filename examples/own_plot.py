"""A researcher's first session with the Python API: run the paper's experiment, shorter, and draw one's own plot.

    python examples/own_plot.py                      # 1 s of the main job, into plot.png and runs/short/
    python examples/own_plot.py --duration 0.1 --out-dir /tmp/x

It loads ``experiments/paper_table1.yaml`` with overrides, runs it in memory (nothing written), prints the
metrics table, plots each controller's x tracking error against time, then runs the same experiment into a
run folder and reads it back with ``dualarm.open_run`` to show the folder gives the same numbers.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")   # no display needed
import matplotlib.pyplot as plt  # noqa: E402

import dualarm  # noqa: E402

EXPERIMENT = Path(__file__).resolve().parent.parent / "experiments" / "paper_table1.yaml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=1.0, help="simulated time, s (default 1)")
    parser.add_argument("--out-dir", type=Path, default=Path("."), help="where plot.png and runs/ go (default .)")
    args = parser.parse_args()

    config = dualarm.load_experiment(EXPERIMENT, {"timing.duration": args.duration, "ablations": [],
                                                  "outputs.animation": False})
    run = dualarm.run(config)                       # in memory: nothing written
    print(run.status)
    print(run.metrics[["status", "rmse_x", "rmse_y", "rmse_theta", "improvement_pct_x"]].to_string())

    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=150)
    for name in run.controllers:
        frame = run.timeseries(name)                # columns t, z_1..z_3, e_1..e_3, tau_1..tau_6, ...
        ax.plot(frame.t, frame.e_1 * 1e6, label=name)
    ax.set(xlabel="t (s)", ylabel="x tracking error (µm)", title=f"{config.name}, {args.duration:g} s")
    ax.legend()
    fig.tight_layout()
    args.out_dir.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out_dir / "plot.png")
    print(f"wrote {args.out_dir / 'plot.png'}")

    saved = dualarm.run(config, out=args.out_dir / "runs" / "short")   # the folder dualarm run --out writes
    again = dualarm.open_run(saved.path)
    worst = max(abs(again.timeseries(n).e_1 - run.timeseries(n).e_1).max() for n in run.controllers)
    print(f"{saved.path}: status {again.status}, largest difference in e_1 from the in-memory run: {worst:.1e} m")


if __name__ == "__main__":
    main()
