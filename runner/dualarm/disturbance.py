"""Joint disturbance torques ``tau_d(t)`` (6,), N m, applied to the plant identically for every controller.

Kinds:

- ``none``: zero.
- ``authors``: the signals of the authors' code (their ``noise_add.m``; ``docs/math.md``), the same on
  both arms, joints 1..3 (t in s, N m)::

      d1 = 2 cos(5t) - sin(8.1t) - sin(2.5t) cos(3.5t) - sin(10.5t + 3)
      d2 = cos(8t)^2 + sin(4.5t - 2) + 3 sin(7t) cos(2t) sin(t) - cos(6.5t)
      d3 = 0.2 (sin(4t) - cos(3.2t) + sin(7t + 5))

- ``paper_fig2``: the disturbance the paper's Fig. 2 plots: ``5 d1, 5 d2, 10 d3`` on both arms (a least
  squares fit of the digitised figure gives factors 4.99, 4.99 and 9.96 with sub-pixel residuals;
  ``docs/authors-model.md``, "The disturbance of Fig. 2"). ``authors`` x 5 has half its joint 3.

- ``sinusoids``: a sum of ``amplitude sin(2 pi frequency t + phase)`` terms, each on chosen joints.
- ``noise``: seeded band-limited noise, per joint a sum of ``components`` sinusoids at frequencies
  ``k cutoff / components`` (k = 1..components) with random phases and equal amplitudes scaled to
  the requested RMS; deterministic given the seed, with no energy above ``cutoff``.

Every kind is multiplied by ``scale``. ``random_phase`` (with a seed) randomises the phases of
``sinusoids`` and shifts each joint's ``authors`` (``paper_fig2``) signal by a random time offset in [0, 2 pi) s,
for Monte Carlo runs.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

Finite = Annotated[float, Field(allow_inf_nan=False)]
Joint = Annotated[int, Field(ge=1, le=6, strict=True)]
#: Largest frequency (Hz) of a sinusoid or of the noise band: 2 pi f t must stay finite and
#: meaningful in double precision (f = 1e308 made it inf, and the disturbance NaN); 1e6 Hz is already
#: far above the Nyquist frequency 1 / (2 control_period) of any control period past 1 µs, above
#: which the disturbance only aliases on the control grid.
MAX_FREQUENCY = 1e6


class Sinusoid(BaseModel):
    """``amplitude sin(2 pi frequency t + phase)`` on the listed joints (1-based, 1..3 arm 1, 4..6 arm 2)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    amplitude: Finite                                   # N m
    frequency: Annotated[float, Field(ge=0.0, le=MAX_FREQUENCY, allow_inf_nan=False)]   # Hz
    phase: Finite = 0.0                                 # rad
    joints: list[Joint] = Field(default=[1, 2, 3, 4, 5, 6], min_length=1)


class NoiseSettings(BaseModel):
    """Band-limited noise: RMS per joint (N m), cutoff (Hz), number of sinusoidal components."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    rms: Annotated[float, Field(ge=0.0, allow_inf_nan=False)] = 1.0
    cutoff: Annotated[float, Field(gt=0.0, le=MAX_FREQUENCY, allow_inf_nan=False)] = 5.0
    components: Annotated[int, Field(ge=1, le=4096, strict=True)] = 64


class DisturbanceSettings(BaseModel):
    """Which disturbance acts on the joints, and its parameters.

    Attributes
    ----------
    kind : "none" | "authors" | "paper_fig2" | "sinusoids" | "noise"
    scale : multiplies the whole signal (1)
    sinusoids : terms of kind "sinusoids"
    noise : parameters of kind "noise"
    seed : int or None; the seed of ``noise`` and of ``random_phase`` unless the caller passes one
    random_phase : randomise phases (sinusoids) or time offsets (authors) from the seed
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["none", "authors", "paper_fig2", "sinusoids", "noise"] = "authors"
    scale: Finite = 1.0
    sinusoids: list[Sinusoid] = Field(default_factory=list)
    noise: NoiseSettings = Field(default_factory=NoiseSettings)
    seed: Annotated[int, Field(ge=0, lt=2**64, strict=True)] | None = None
    random_phase: bool = False

    @model_validator(mode="after")
    def _consistent(self) -> "DisturbanceSettings":
        if self.kind == "sinusoids" and not self.sinusoids:
            raise ValueError("kind 'sinusoids' needs at least one entry in 'sinusoids'")
        if self.kind != "sinusoids" and self.sinusoids:
            raise ValueError(f"'sinusoids' is given but kind is {self.kind!r}")
        return self


class Disturbance:
    """A disturbance signal ``tau_d(t)``; build it with :func:`make_disturbance`."""

    def __init__(self, settings: DisturbanceSettings, seed: int | None) -> None:
        self.settings = settings
        self.seed = seed
        rng = np.random.default_rng(seed)
        randomise = settings.random_phase and seed is not None
        self._offsets = rng.uniform(0.0, 2.0 * np.pi, 6) if randomise else np.zeros(6)   # s, authors, paper_fig2
        if settings.kind == "sinusoids":
            terms = settings.sinusoids
            self._amplitude = np.zeros((len(terms), 6))
            for i, term in enumerate(terms):
                self._amplitude[i, np.array(term.joints) - 1] = term.amplitude
            self._omega = np.array([2.0 * np.pi * term.frequency for term in terms])
            phase = np.array([term.phase for term in terms])
            self._phase = phase[:, None] + (rng.uniform(0.0, 2.0 * np.pi, (len(terms), 6)) if randomise else 0.0)
        elif settings.kind == "noise":
            if seed is None:
                raise ValueError("a 'noise' disturbance needs a seed (disturbance.seed or the experiment's seed)")
            n = settings.noise.components
            self._omega = 2.0 * np.pi * settings.noise.cutoff * np.arange(1, n + 1) / n
            self._phase = rng.uniform(0.0, 2.0 * np.pi, (n, 6))
            self._amplitude = np.full((n, 6), settings.noise.rms * np.sqrt(2.0 / n))

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        """Disturbance torques at times t.

        Parameters
        ----------
        t : ndarray, shape (N,) or scalar, s

        Returns
        -------
        tau_d : ndarray, shape (N, 6), N m (arm 1 joints 1..3, then arm 2)
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        kind = self.settings.kind
        if kind == "none":
            return np.zeros((t.size, 6))
        if kind in ("authors", "paper_fig2"):
            out = _authors(t[:, None] + self._offsets)
            if kind == "paper_fig2":
                out *= PAPER_FIG2_FACTORS
        else:
            out = np.einsum("kj,nkj->nj", self._amplitude,
                            np.sin(self._omega[None, :, None] * t[:, None, None] + self._phase))
        return self.settings.scale * out


#: The paper's Fig. 2 in units of the authors' d1, d2, d3, per column (joints 1..3 of each arm).
PAPER_FIG2_FACTORS = np.array([5.0, 5.0, 10.0, 5.0, 5.0, 10.0])


def _authors(t: np.ndarray) -> np.ndarray:
    """The authors' d1, d2, d3 (N m) at times t (N, 6), per column: joints 1..3 of each arm."""
    d = np.empty_like(t)
    for arm in range(2):
        t1, t2, t3 = t[:, 3 * arm], t[:, 3 * arm + 1], t[:, 3 * arm + 2]
        d[:, 3 * arm] = 2 * np.cos(5 * t1) - np.sin(8.1 * t1) - np.sin(2.5 * t1) * np.cos(3.5 * t1) - np.sin(10.5 * t1 + 3)
        d[:, 3 * arm + 1] = (np.cos(8 * t2) ** 2 + np.sin(4.5 * t2 - 2) + 3 * np.sin(7 * t2) * np.cos(2 * t2) * np.sin(t2)
                             - np.cos(6.5 * t2))
        d[:, 3 * arm + 2] = 0.2 * (np.sin(4 * t3) - np.cos(3.2 * t3) + np.sin(7 * t3 + 5))
    return d


def describe(settings: DisturbanceSettings) -> str:
    """The disturbance in a few words, for reports: e.g. "the paper's Fig. 2 signals (5 d1, 5 d2, 10 d3) x 1"."""
    what = {"none": "none", "authors": "the authors' signals (d1, d2, d3)",
            "paper_fig2": "the paper's Fig. 2 signals (5 d1, 5 d2, 10 d3)",
            "sinusoids": f"{len(settings.sinusoids)} sinusoids",
            "noise": f"band-limited noise (RMS {settings.noise.rms:g} N m, cutoff {settings.noise.cutoff:g} Hz)"}
    return what[settings.kind] + ("" if settings.kind == "none" else f" x {settings.scale:g}")


def make_disturbance(settings: DisturbanceSettings, seed: int | None = None) -> Disturbance:
    """The disturbance of ``settings``; ``seed`` (e.g. a Monte Carlo draw) overrides ``settings.seed``."""
    return Disturbance(settings, seed if seed is not None else settings.seed)
