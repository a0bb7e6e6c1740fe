"""The external force d(t) of the plant: a sum of components, evaluated at any time (the RK4
stage times fall between plant steps). The controller never sees it; the trace records it."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from afsmc.scenario import (
    ConstantDisturbance,
    DisturbanceComponent,
    NoiseDisturbance,
    SineDisturbance,
    StepDisturbance,
)


class _FilteredNoise:
    """Gaussian noise through a first-order low-pass at cutoff_hz, scaled to std_N, sampled
    on a fixed grid and linearly interpolated, so d(t) is a deterministic function of t for a
    given seed (RK4 evaluates it at stage times between the grid points)."""

    def __init__(self, comp: NoiseDisturbance, duration_s: float, grid_dt_s: float) -> None:
        n = int(math.ceil((duration_s + 1.0) / grid_dt_s)) + 2
        rng = np.random.default_rng(comp.seed)
        white = rng.standard_normal(n)
        a = math.exp(-2.0 * math.pi * comp.cutoff_hz * grid_dt_s)
        # Stationary variance of y[k] = a y[k-1] + sqrt(1-a^2) w[k] is 1: scale by std_N.
        gain = math.sqrt(1.0 - a * a)
        y = np.empty(n)
        y[0] = white[0]
        for k in range(1, n):
            y[k] = a * y[k - 1] + gain * white[k]
        self.values = comp.std_N * y
        self.dt = grid_dt_s

    def __call__(self, t_s: float) -> float:
        x = t_s / self.dt
        k = min(max(int(x), 0), len(self.values) - 2)
        f = x - k
        return float((1.0 - f) * self.values[k] + f * self.values[k + 1])


class Disturbance:
    """d(t) in newtons, the sum of the scenario's components."""

    def __init__(self, components: Sequence[DisturbanceComponent], duration_s: float,
                 plant_dt_s: float) -> None:
        self._sines = [(c.amplitude_N, 2.0 * math.pi * c.frequency_hz, c.phase_rad)
                       for c in components if isinstance(c, SineDisturbance)]
        self._steps = [(c.time_s, c.amplitude_N) for c in components if isinstance(c, StepDisturbance)]
        self._constant = sum(c.value_N for c in components if isinstance(c, ConstantDisturbance))
        self._noise = [_FilteredNoise(c, duration_s, plant_dt_s / 2.0)
                       for c in components if isinstance(c, NoiseDisturbance)]

    def __call__(self, t_s: float) -> float:
        d = self._constant
        for amp, w, ph in self._sines:
            d += amp * math.sin(w * t_s + ph)
        for t0, amp in self._steps:
            if t_s >= t0:
                d += amp
        for noise in self._noise:
            d += noise(t_s)
        return d
