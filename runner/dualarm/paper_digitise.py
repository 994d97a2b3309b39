"""Digitise the paper's Figs. 2-5 from the image of its page, into the samples ``paper_figures`` draws.

``python -m dualarm.paper_digitise PNG [--out CSV]`` reads the image the paper's authors publish with their
code (``figure6.png`` of github.com/dorecasan/dual_arm_robot_rbf_terminal_smc, commit 30d3583; the same
bytes as the paper's Figs. 2-5) and writes, for every pixel column of each panel, the centre of each
curve in data units (s; N m, m, rad). The panels' calibration (the pixel rows and columns of their
grid lines, read off the image) holds for that image only, so its sha256 is checked first.

Every curve is found by its colour (MATLAB's blue, red and green of the paper). A curve hidden in a
column under another line (the paper draws SP over NN-FTSMC and FTSMC over both) is taken where its
visible neighbour column lies inside the covering line, followed column by column (the covering line's
centre, flagged ``visible = 0``); where no covering line continues it, the column is left out. The
resolution is about a pixel: 0.21 N m (Fig. 2), 3.6 mm (Fig. 3), 2.6 mm (Fig. 4), 2.6 mrad (Fig. 5); lines
are 3-5 pixels wide. Run it from the repository's root (the default ``--out``).

The committed output is ``dualarm/data/paper_figs2-5_digitised.csv`` (read by :func:`read_digitised`).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from dualarm.files import write_text

#: sha256 of the image the calibration below was read from.
IMAGE_SHA256 = "1f0468b84c8601d77e28d0ccfdc21726c0d6aba412b691099d23275a1ec98fe7"
#: The paper's line colours (RGB) and the largest colour distance (sum of |difference|) counted as the line.
COLOURS = {"blue": (0, 114, 189), "red": (255, 0, 0), "green": (119, 172, 48)}
TOLERANCE = 60
#: Largest move (pixel rows) of a hidden curve from one column to the next.
STEP = 3
#: What each colour is in each figure.
CURVES = {"fig2": {"blue": "joint 1", "red": "joint 2", "green": "joint 3"},
          "fig3": {"blue": "NN-FTSMC", "red": "SP", "green": "FTSMC"}}
CURVES["fig4"] = CURVES["fig5"] = CURVES["fig3"]
DIGITISED = "paper_figs2-5_digitised.csv"


@dataclass(frozen=True)
class Panel:
    """One plot of the page: two grid lines per axis as (pixel, value), the plot area and the legend box.

    Pixels are (column, row) of the image; ``box`` and ``legend`` are (column0, row0, column1, row1)."""

    x_grid: tuple[tuple[float, float], tuple[float, float]]
    y_grid: tuple[tuple[float, float], tuple[float, float]]
    box: tuple[int, int, int, int]
    legend: tuple[int, int, int, int] | None

    def t(self, column: float) -> float:
        (c0, t0), (c1, t1) = self.x_grid
        return t0 + (column - c0) * (t1 - t0) / (c1 - c0)

    def value(self, row: float) -> float:
        (r0, v0), (r1, v1) = self.y_grid
        return v0 + (row - r0) * (v1 - v0) / (r1 - r0)


#: The grid lines of each panel, read off the image (pixel centres of the dotted lines and frames).
PANELS = {
    "fig2": Panel(((265.0, 0.0), (859.0, 3.0)), ((22.5, 20.0), (167.5, -10.0)), (266, 11, 859, 192), None),
    "fig3": Panel(((132.0, 0.0), (486.0, 3.0)), ((359.0, 1.2), (556.0, 0.5)), (133, 333, 486, 570),
                  (360, 519, 490, 572)),
    "fig4": Panel(((598.5, 0.0), (963.0, 3.0)), ((350.0, 1.9), (544.5, 1.4)), (600, 333, 963, 570),
                  (834, 518, 966, 570)),
    "fig5": Panel(((202.0, 0.0), (894.0, 3.0)), ((796.0, 0.0), (678.5, 0.3)), (203, 642, 894, 813),
                  (718, 738, 897, 802)),
}


def _runs(rows: np.ndarray) -> list[tuple[int, int]]:
    """Consecutive runs of the sorted pixel rows ``rows`` as (first, last)."""
    if rows.size == 0:
        return []
    cuts = np.where(np.diff(rows) > 1)[0]
    return [(int(rows[a]), int(rows[b])) for a, b in zip(np.r_[0, cuts + 1], np.r_[cuts, rows.size - 1])]


def _track_hidden(centre: np.ndarray, lines: np.ndarray) -> np.ndarray:
    """``centre`` (row per column, NaN where the curve is not seen) with its hidden columns filled: from the
    nearest seen column outwards, the centre of the covering line (a run of ``lines``, any curve's pixels)
    within :data:`STEP` rows of the row one column before; NaN where no covering line continues it."""
    rows = centre.copy()
    for order in (range(rows.size), range(rows.size - 1, -1, -1)):   # forwards, then backwards for a hidden start
        last = np.nan
        for j in order:
            if np.isfinite(rows[j]):
                last = rows[j]
                continue
            if not np.isfinite(last):
                continue
            near = [0.5 * (a + b) for a, b in _runs(np.where(lines[:, j])[0]) if a - STEP <= last <= b + STEP]
            if near:
                last = rows[j] = min(near, key=lambda r: abs(r - last))
            else:
                last = np.nan
    return rows


def digitise(rgb: np.ndarray) -> list[tuple[str, str, float, float, int]]:
    """Samples (figure, curve, t, value, visible) of every panel of the page ``rgb`` (H, W, 3) ints."""
    out = []
    for fig, panel in PANELS.items():
        c0, r0, c1, r1 = panel.box
        area = rgb[r0:r1, c0:c1].astype(int)
        masks = {name: np.abs(area - np.array(c)).sum(axis=2) < TOLERANCE for name, c in COLOURS.items()}
        anything = np.zeros(area.shape[:2], dtype=bool)
        for m in masks.values():
            anything |= m
        if panel.legend is not None:
            lc0, lr0, lc1, lr1 = panel.legend
            for m in (*masks.values(), anything):
                m[max(lr0 - r0, 0):lr1 - r0, max(lc0 - c0, 0):lc1 - c0] = False
        for colour, curve in CURVES[fig].items():
            centre = np.full(c1 - c0, np.nan)
            for j in range(c1 - c0):
                runs = _runs(np.where(masks[colour][:, j])[0])
                if runs:   # the thickest run is the line (thin runs are antialiasing of another line)
                    a, b = max(runs, key=lambda r: r[1] - r[0])
                    centre[j] = 0.5 * (a + b)
            rows = _track_hidden(centre, anything)
            for j in np.where(np.isfinite(rows))[0]:
                out.append((fig, curve, round(panel.t(c0 + j), 5), round(panel.value(r0 + rows[j]), 5),
                            int(np.isfinite(centre[j]))))
    return out


def write_csv(samples: list[tuple[str, str, float, float, int]], out: Path) -> None:
    """The samples as CSV (header ``figure,curve,t,value,visible``), written atomically (:mod:`dualarm.files`)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(("figure", "curve", "t", "value", "visible"))
    writer.writerows(samples)
    write_text(out, buffer.getvalue())


def read_digitised() -> dict[tuple[str, str], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The committed samples: (figure, curve) -> (t, value, visible) arrays, t increasing."""
    text = resources.files("dualarm").joinpath("data", DIGITISED).read_text(encoding="utf-8")
    rows: dict[tuple[str, str], list[tuple[float, float, int]]] = {}
    for row in csv.DictReader(io.StringIO(text)):
        rows.setdefault((row["figure"], row["curve"]), []).append(
            (float(row["t"]), float(row["value"]), int(row["visible"])))
    return {key: tuple(np.array(col) for col in zip(*sorted(values))) for key, values in rows.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m dualarm.paper_digitise", description=__doc__.split("\n")[0])
    parser.add_argument("png", type=Path, help="figure6.png of the authors' repository (the paper's Figs. 2-5)")
    parser.add_argument("--out", type=Path, default=Path("runner/dualarm/data") / DIGITISED)
    args = parser.parse_args(argv)
    data = args.png.read_bytes()
    if hashlib.sha256(data).hexdigest() != IMAGE_SHA256:
        print(f"{args.png}: not the image this calibration was read from (expected sha256 {IMAGE_SHA256})",
              file=sys.stderr)
        return 2
    from PIL import Image

    samples = digitise(np.asarray(Image.open(io.BytesIO(data)).convert("RGB")))
    write_csv(samples, args.out)
    print(f"{len(samples)} samples -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
