"""The sensor faults of a scenario's `[faults]` table (afsmc.faultspec.SensorFault), applied
to the Bar30's conversions where the sensor makes them: before any link, so that over every
link and in process the board gets the same faulty words. protocol/FAULTS.md says what each
does and what the board does about it.

Every conversion instant still draws the sensor's noise exactly once, faulted or not, so the
words after a window are the fault-free run's words."""

from __future__ import annotations

import random
from typing import Callable

from afsmc.faultspec import SENSOR_KINDS, SensorFault

ADC_MAX = (1 << 24) - 1
Words = tuple[int, int]


class BaroFaults:
    """`convert(t, clean, delayed)` -> the words the board gets for a conversion at time t.
    clean() gives the sensor's words of the depth at t (one noise draw); delayed(s) the words
    of the depth s earlier (one noise draw, instead of clean's)."""

    def __init__(self, faults: tuple[SensorFault, ...], seed: int) -> None:
        self.faults = faults
        # its own stream: the sensor's noise and the link injector's are untouched by it
        self.rng = random.Random(f"sensor-faults:{seed}")
        self.last_good: Words | None = None
        self.injected = {k: 0 for k in SENSOR_KINDS}

    def at(self, t: float) -> SensorFault | None:
        for f in self.faults:
            if f.window.holds(t):
                return f
        return None

    def convert(self, t: float, clean: Callable[[], Words],
                delayed: Callable[[float], Words]) -> Words:
        f = self.at(t)
        if f is None:
            w = clean()
            self.last_good = w
            return w
        if f.kind == "sensor_delayed":
            self.injected[f.kind] += 1
            return delayed(f.value)
        w = clean()
        if f.kind == "sensor_off":
            out: Words = (0, 0)
        elif f.kind == "sensor_stuck":
            out = self.last_good if self.last_good is not None else w
            self.last_good = out
        elif f.kind == "sensor_garbage":
            out = (self.rng.randint(1, ADC_MAX), self.rng.randint(1, ADC_MAX))
        elif f.kind == "sensor_intermittent":
            if self.rng.random() >= f.value:
                self.last_good = w
                return w
            out = (0, 0)
        else:  # faultspec admits only the kinds above
            raise AssertionError(f.kind)
        self.injected[f.kind] += 1
        return out
