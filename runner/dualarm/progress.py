"""Progress of a whole job (simulations, stability, plots, animation, report) on stderr, by stage.

On a terminal a tqdm bar counts every unit of work of the job (a controller run, a controller's stability
prediction, a plot, the animation, the report) and names the stages with what is done of each; anywhere else
(a log, a pipe, CI) one line per stage goes to stderr when the stage starts and when it ends, with its time;
``quiet`` prints nothing. Units may finish in any order and in another thread (the run's worker processes
report through futures): every method is thread-safe.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import IO, Literal

Mode = Literal["bar", "lines", "quiet"]


def progress_mode(quiet: bool, stream: IO[str] | None = None) -> Mode:
    """The mode for a command: "quiet" if asked, "bar" on a terminal, else "lines"."""
    stream = sys.stderr if stream is None else stream
    if quiet:
        return "quiet"
    return "bar" if stream.isatty() else "lines"


class Progress:
    """The stages of one job and how many of their units are done.

    Parameters
    ----------
    job : the job's name (the experiment's), in every line
    mode : "bar" | "lines" | "quiet" (:func:`progress_mode`)
    stream : where to write (stderr)
    """

    def __init__(self, job: str, mode: Mode = "quiet", stream: IO[str] | None = None) -> None:
        self.job, self.mode = job, mode
        self.stream = sys.stderr if stream is None else stream
        self._lock = threading.Lock()
        self._stages: dict[str, list] = {}        # name -> [done, total, started at, ended]
        self._started = time.perf_counter()
        self._bar = None

    def stage(self, name: str, total: int) -> None:
        """Announce a stage of ``total`` units (adds to it if announced before)."""
        if total <= 0:
            return
        with self._lock:
            entry = self._stages.get(name)
            if entry is None:
                self._stages[name] = [0, total, time.perf_counter(), False]
                if self.mode == "lines":
                    self._line(f"{name}: {total} to do")
            else:
                entry[1] += total
                entry[3] = False
            if self.mode == "bar":
                self._ensure_bar()
                self._bar.total = sum(e[1] for e in self._stages.values())
                self._describe()

    def advance(self, name: str, units: int = 1) -> None:
        """``units`` of stage ``name`` are done."""
        with self._lock:
            entry = self._stages[name]
            entry[0] += units
            if entry[0] >= entry[1] and not entry[3]:
                entry[3] = True
                if self.mode == "lines":
                    self._line(f"{name}: done ({entry[1]}, {time.perf_counter() - entry[2]:.1f} s)")
            if self.mode == "bar":
                self._bar.update(units)
                self._describe()

    def message(self, text: str) -> None:
        """Print one line (above the bar on a terminal; also when quiet: messages are results, not progress)."""
        with self._lock:
            if self._bar is not None:
                self._bar.write(text, file=self.stream)
            else:
                print(text, file=self.stream, flush=True)

    def close(self) -> None:
        """End the display (the bar is removed; lines mode says the job's total time)."""
        with self._lock:
            if self._bar is not None:
                self._bar.close()
                self._bar = None
            elif self.mode == "lines" and self._stages:
                self._line(f"finished in {time.perf_counter() - self._started:.1f} s")

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _line(self, text: str) -> None:
        print(f"{self.job}: {text}", file=self.stream, flush=True)

    def _ensure_bar(self) -> None:
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(total=0, unit="task", desc=self.job, file=self.stream, leave=False, dynamic_ncols=True)

    def _describe(self) -> None:
        """The bar's text: every stage with its count, the unfinished ones first."""
        parts = [f"{name} {done}/{total}" for name, (done, total, _, ended) in self._stages.items() if not ended]
        self._bar.set_postfix_str(", ".join(parts) or "done", refresh=False)
