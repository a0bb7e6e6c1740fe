"""The Blue Robotics Bar30 (MS5837-30BA) as the host emulates it: from a true pressure and
temperature to the raw 24-bit words D1 (pressure) and D2 (temperature) the board reads.

The raw words come from INVERTING the datasheet's integer compensation (MS5837-30BA rev C2
12/2019, p. 11-12): `compensate` is the datasheet's forward function, written here in Python
integers (floor division, the rule that reproduces the datasheet's worked example); `encode`
finds, by bisection on it, the smallest D2 whose second-order TEMP2 is the wanted temperature
and then the smallest D1 whose second-order P2 is the wanted pressure, both in the sensor's
output counts (0.01 degC, 0.1 mbar). So `compensate(encode(p, T)) == (round(10 p),
round(100 T))` for every p, T in range: the round trip the tests check. Both functions are
nondecreasing in their word, and one count of D1 (D2) moves P2 (TEMP2) by less than one
output count, so every output value is reached.

OSR: the datasheet gives 0.2 mbar RMS resolution and 16.4 ms conversion time at OSR 8192 and
about 0.5 ms at OSR 256; in between this model scales the conversion time with OSR and the
RMS noise with 1 / sqrt(OSR) (an oversampling average): a model, stated as one.

Nothing here is shared with the firmware (firmware/sensor/ms5837.c): the CRC is computed as a
polynomial remainder, not with the datasheet's shift loop."""

from __future__ import annotations

import math
from dataclasses import dataclass

ADC_MAX = (1 << 24) - 1
G = 9.80665
P_MAX_DMBAR = 300000

# the datasheet's example calibration (C1..C6), with C0 = CRC << 12 | version 0x1A << 5
DATASHEET_C = (34982, 36352, 20328, 22354, 26646, 26146)
VERSION_30BA = 0x1A

# OSR -> (conversion time of one word, s; RMS pressure noise, mbar)
OSR_TABLE = {osr: (16.44e-3 * osr / 8192, 0.2 * math.sqrt(8192 / osr))
             for osr in (256, 512, 1024, 2048, 4096, 8192)}


class PromError(ValueError):
    """A PROM that the board would refuse (bad CRC, a word out of 16 bits)."""


def crc4(prom: list[int] | tuple[int, ...]) -> int:
    """The PROM's CRC-4: the 8 words (C0's CRC nibble and word 7 as 0) as one 128-bit number,
    shifted right by 4, reduced modulo x^4 + x + 1 over GF(2). (Equal to the datasheet's
    byte-wise shift loop; the firmware implements that loop, the tests compare the two.)"""
    if len(prom) != 7:
        raise PromError(f"the PROM has 7 words C0..C6, got {len(prom)}")
    words = [prom[0] & 0x0FFF, *prom[1:7], 0]
    m = 0
    for w in words:
        if not 0 <= w <= 0xFFFF:
            raise PromError(f"PROM word {w} is not a 16-bit word")
        m = (m << 16) | w
    m >>= 4
    while m.bit_length() > 4:
        m ^= 0b10011 << (m.bit_length() - 5)
    return m


def make_prom(c: tuple[int, ...] = DATASHEET_C, version: int = VERSION_30BA) -> tuple[int, ...]:
    """C0..C6 with a correct CRC nibble in C0."""
    body = ((version & 0x7F) << 5,) + tuple(c)
    return ((crc4(body) << 12) | body[0],) + tuple(c)


DEFAULT_PROM = make_prom()


def check_prom(prom: tuple[int, ...] | list[int]) -> None:
    """Raises PromError naming the problem if the board would refuse this PROM."""
    want = crc4(prom)
    got = prom[0] >> 12
    if want != got:
        raise PromError(f"PROM CRC mismatch: C0 = 0x{prom[0]:04X} carries CRC {got}, "
                        f"the words give {want}")


def compensate(prom, d1: int, d2: int) -> tuple[int, int]:
    """The datasheet's first- and second-order compensation: (TEMP2 in 0.01 degC, P2 in
    0.1 mbar). Python integers; `//` is floor division, the datasheet example's rule."""
    c1, c2, c3, c4, c5, c6 = prom[1:7]
    dt = d2 - c5 * 2**8
    temp = 2000 + dt * c6 // 2**23
    off = c2 * 2**16 + c4 * dt // 2**7
    sens = c1 * 2**15 + c3 * dt // 2**8
    if temp < 2000:
        ti = 3 * dt * dt // 2**33
        offi = 3 * (temp - 2000) ** 2 // 2
        sensi = 5 * (temp - 2000) ** 2 // 8
        if temp < -1500:
            offi += 7 * (temp + 1500) ** 2
            sensi += 4 * (temp + 1500) ** 2
    else:
        ti = 2 * dt * dt // 2**37
        offi = (temp - 2000) ** 2 // 16
        sensi = 0
    p2 = (d1 * (sens - sensi) // 2**21 - (off - offi)) // 2**13
    return temp - ti, p2


def _first_at_least(f, target: int, lo: int = 1, hi: int = ADC_MAX) -> int:
    """Smallest x in [lo, hi] with f(x) >= target (f nondecreasing); hi if none."""
    while lo < hi:
        mid = (lo + hi) // 2
        if f(mid) >= target:
            hi = mid
        else:
            lo = mid + 1
    return lo


def encode_counts(prom, p_dmbar: int, temp_cdeg: int) -> tuple[int, int]:
    """(D1, D2) whose compensation gives exactly (temp_cdeg, p_dmbar), when reachable."""
    d2 = _first_at_least(lambda x: compensate(prom, 1, x)[0], temp_cdeg)
    d1 = _first_at_least(lambda x: compensate(prom, x, d2)[1], p_dmbar)
    return d1, d2


def encode(prom, pressure_mbar: float, temperature_c: float) -> tuple[int, int]:
    """(D1, D2) for a pressure (mbar) and temperature (degC): their counts rounded to the
    sensor's output resolution (0.1 mbar, 0.01 degC), then `encode_counts`."""
    p = int(round(pressure_mbar * 10.0))
    t = int(round(temperature_c * 100.0))
    if not 0 <= p <= P_MAX_DMBAR:
        raise ValueError(f"pressure {pressure_mbar} mbar outside the 30BA's 0..30000 mbar")
    if not -4000 <= t <= 8500:
        raise ValueError(f"temperature {temperature_c} degC outside -40..85 degC")
    return encode_counts(prom, p, t)


def pressure_mbar(depth_m: float, density_kg_m3: float, surface_mbar: float) -> float:
    """Absolute pressure at a depth: surface + rho g z (1 mbar = 100 Pa)."""
    return surface_mbar + density_kg_m3 * G * depth_m / 100.0


@dataclass
class Ms5837Model:
    """One Bar30 with its errors. `words(t, depth_m, rng)` gives the (D1, D2) of a sample
    taken at time t of a vehicle at depth_m: pressure + bias + drift t + Gaussian noise."""

    prom: tuple[int, ...] = DEFAULT_PROM
    osr: int = 4096
    noise_mbar: float | None = None       # None: the OSR's RMS resolution
    bias_mbar: float = 0.0
    drift_mbar_per_s: float = 0.0
    density_kg_m3: float = 1025.0
    surface_mbar: float = 1013.25
    temperature_c: float = 15.0

    def __post_init__(self) -> None:
        check_prom(self.prom)
        if self.osr not in OSR_TABLE:
            raise ValueError(f"osr {self.osr}: one of {sorted(OSR_TABLE)}")
        self._d2: int | None = None

    @property
    def conversion_s(self) -> float:
        return OSR_TABLE[self.osr][0]

    @property
    def noise_rms_mbar(self) -> float:
        return OSR_TABLE[self.osr][1] if self.noise_mbar is None else self.noise_mbar

    def words(self, t_s: float, depth_m: float, rng) -> tuple[int, int]:
        p = pressure_mbar(depth_m, self.density_kg_m3, self.surface_mbar)
        p += self.bias_mbar + self.drift_mbar_per_s * t_s
        if self.noise_rms_mbar > 0.0:
            p += float(rng.normal(0.0, self.noise_rms_mbar))
        p_counts = min(max(int(round(p * 10.0)), 0), P_MAX_DMBAR)
        if self._d2 is None:  # the temperature is constant: D2 once
            self._d2 = encode(self.prom, self.surface_mbar, self.temperature_c)[1]
        d1 = _first_at_least(lambda x: compensate(self.prom, x, self._d2)[1], p_counts)
        return d1, self._d2
