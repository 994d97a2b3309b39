"""A GIF of the two arms carrying the object, one panel per controller, with the reference path.

Geometry comes from the plant package: :class:`dualarm_plant.PlanarArms` for the arms
(link lengths, bases; its ``forward_kinematics`` places the hands) and
:class:`dualarm_plant.Grasp` for the contact points on the object. The recorded
joint angles ``q`` and object pose ``z`` of each controller are drawn as they are.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
from PIL import Image
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from dualarm_plant import Grasp, PlanarArms, PlantParams

from .files import atomic_file
from .plots import TITLE_AT_TOP, canvas_rgb, columns

#: Frames per simulated second, and the most frames in one GIF (longer runs are sampled sparser).
FPS = 15
MAX_FRAMES = 60
DPI = 100
#: Font sizes, points: at DPI these stay legible in a GIF shown at its own size (10 pt = 14 px).
FONT = {"title": 12, "panel": 11, "label": 10, "ticks": 9, "legend": 10}


def joint_points(arms: PlanarArms, q: np.ndarray) -> np.ndarray:
    """Base, joint 2, joint 3 and hand positions of both arms, shape (2, 4, 2), m, from q (2, 3) rad.

    Link k ends ``l_k [cos phi_k, sin phi_k]`` after its proximal joint, ``phi = cumsum(q)``;
    the last point equals ``arms.forward_kinematics(q)[:, :2]``.
    """
    phi = np.cumsum(q, axis=1)
    steps = arms.lengths[:, :, None] * np.stack([np.cos(phi), np.sin(phi)], axis=2)   # (2, 3, 2)
    points = np.empty((2, 4, 2))
    points[:, 0] = arms.bases
    points[:, 1:] = arms.bases[:, None, :] + np.cumsum(steps, axis=1)
    return points


def object_outline(params: PlantParams, z: np.ndarray) -> np.ndarray:
    """Corners of the object's box at pose z (3,), shape (5, 2), m, closed (first corner repeated)."""
    w, h = params.object_size
    corners = np.array([[-w, -h], [w, -h], [w, h], [-w, h], [-w, -h]]) / 2.0
    c, s = math.cos(z[2]), math.sin(z[2])
    return z[:2] + corners @ np.array([[c, s], [-s, c]])


def frame_times(t_end: float, fps: int = FPS, max_frames: int = MAX_FRAMES) -> np.ndarray:
    """Times drawn, s: ``fps`` per simulated second, at most ``max_frames``, first and last included."""
    frames = int(min(max_frames, max(2, round(t_end * fps) + 1)))
    return np.linspace(0.0, t_end, frames)


def _sample_rows(t: np.ndarray, finite: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Index of the last finite sample at or before each time (a diverged run freezes at its last pose)."""
    good = np.flatnonzero(finite)
    pos = np.searchsorted(t[good], times, side="right") - 1
    return good[np.clip(pos, 0, good.size - 1)]


def _shared_palette(images: list[Image.Image]) -> list[Image.Image]:
    """All frames on one 64-colour palette taken from the first and last frame (together they hold every
    colour drawn); about 7x faster than Pillow quantizing each frame on its own."""
    both = Image.new("RGB", (images[0].width, 2 * images[0].height))
    both.paste(images[0], (0, 0))
    both.paste(images[-1], (0, images[0].height))
    palette = both.quantize(colors=64)
    return [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]


def write_animation(runs: dict[str, pd.DataFrame], params: PlantParams, path: Path, *, title: str,
                    fps: int = FPS, max_frames: int = MAX_FRAMES, inside: Path | None = None) -> Path:
    """Write the GIF ``path`` atomically (:func:`dualarm.files.atomic_file`: an exclusive temporary, then
    rename; ``inside`` the run folder holding it).

    Parameters
    ----------
    runs : controller name -> timeseries with columns t, q[1..6], z[1..3], z_d[1..3].
    params : the plant's parameters (geometry only is used).
    path : output file, ``.gif``.
    title : figure title (the experiment's name).
    fps, max_frames : see :func:`frame_times`.

    Returns
    -------
    path
    """
    arms, grasp = PlanarArms(params), Grasp(params)
    times = frame_times(max(float(f["t"].iloc[-1]) for f in runs.values()), fps, max_frames)
    panels = []
    for name, frame in runs.items():
        t, q, z = frame["t"].to_numpy(), columns(frame, "q", 6), columns(frame, "z", 3)
        rows = _sample_rows(t, np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(z), axis=1), times)
        chains = np.array([joint_points(arms, q[k].reshape(2, 3)) for k in rows])          # (F, 2, 4, 2)
        boxes = np.array([object_outline(params, z[k]) for k in rows])                      # (F, 5, 2)
        contacts = z[rows, None, :2] + grasp.lever_arms(z[rows, 2])                         # (F, 2, 2)
        panels.append((name, t[rows], chains, boxes, contacts, z[rows, :2], columns(frame, "z_d", 3)))

    everything = np.concatenate([np.concatenate([p[2].reshape(-1, 2), p[3].reshape(-1, 2)]) for p in panels])
    lo, hi = everything.min(axis=0), everything.max(axis=0)
    pad = 0.08 * float(np.max(hi - lo))
    fig = Figure(figsize=(3.6 * len(panels), 3.6), dpi=DPI)
    fig.subplots_adjust(left=0.13, right=0.98, bottom=0.22, top=0.84, wspace=0.3)
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(1, len(panels), squeeze=False)[0])
    fig.suptitle(title, fontsize=FONT["title"])
    artists = []
    for ax, (name, _, _, _, _, _, z_d) in zip(axes, panels):
        ax.set_aspect("equal")
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_title(name, fontsize=FONT["panel"], **TITLE_AT_TOP)
        ax.set_xlabel("x (m)", fontsize=FONT["label"])
        ax.set_ylabel("y (m)", fontsize=FONT["label"])
        ax.tick_params(labelsize=FONT["ticks"])
        ax.plot(z_d[:, 0], z_d[:, 1], color="k", linestyle="--", linewidth=0.8, label="reference")
        arm_lines = [ax.plot([], [], "o-", color=f"C{i}", linewidth=2.0, markersize=3)[0] for i in range(2)]
        box, = ax.plot([], [], color="0.2", linewidth=1.5)
        grips, = ax.plot([], [], "s", color="C3", markersize=3)
        trace, = ax.plot([], [], color="C2", linewidth=0.8, label="object centre")
        clock = ax.text(0.03, 0.95, "", transform=ax.transAxes, fontsize=FONT["label"], va="top")
        artists.append((arm_lines, box, grips, trace, clock))
    fig.legend(*axes[0].get_legend_handles_labels(), loc="lower center", ncol=2, fontsize=FONT["legend"], frameon=False)

    for group in artists:
        for artist in (*group[0], *group[1:]):
            artist.set_animated(True)
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    images = []
    for f in range(times.size):
        fig.canvas.restore_region(background)
        for (_, t_rows, chains, boxes, contacts, centres, _), ax, (arm_lines, box, grips, trace, clock) in zip(
                panels, axes, artists):
            for i, line in enumerate(arm_lines):
                line.set_data(chains[f, i, :, 0], chains[f, i, :, 1])
            box.set_data(boxes[f, :, 0], boxes[f, :, 1])
            grips.set_data(contacts[f, :, 0], contacts[f, :, 1])
            trace.set_data(centres[: f + 1, 0], centres[: f + 1, 1])
            clock.set_text(f"t = {t_rows[f]:.2f} s")
            for artist in (trace, *arm_lines, box, grips, clock):
                ax.draw_artist(artist)
        images.append(canvas_rgb(fig.canvas))
    images = _shared_palette(images)
    with atomic_file(path, inside=inside) as handle:
        images[0].save(handle, format="GIF", save_all=True, append_images=images[1:], duration=round(1000 / fps),
                       loop=0)
    return path
