"""The float64 reference of the board's depth estimator: an alpha-beta filter run at the
control rate, predicting with the accelerometer when there is one, correcting when a depth
measurement arrives. Written from the equations (not from firmware/estimator/depth_est.c):

    predict, every control period dt, with a the vertical acceleration (0 without an
    accelerometer):        z <- z + v dt + a dt^2 / 2,   v <- v + a dt
    correct, when a measurement y arrives (every T):
                           r = y - z,   z <- z + alpha r,   v <- v + (beta / T) r
    start: the first measurement sets z = y, v = 0.

The accelerometer word is a specific force along z (down) in counts: a = raw lsb + offset,
offset = g for a level vehicle. SI units throughout (m, m/s, m/s^2, s)."""

from __future__ import annotations

from dataclasses import dataclass

G = 9.80665


@dataclass
class AlphaBeta:
    alpha: float
    beta: float
    dt_s: float
    meas_period_s: float
    acc_lsb_m_s2: float = 0.0
    acc_offset_m_s2: float = G
    z_m: float = 0.0
    v_m_s: float = 0.0
    initialised: bool = False

    def __post_init__(self) -> None:
        if not 0.0 < self.alpha <= 1.0:
            raise ValueError(f"estimator alpha = {self.alpha}: must be in (0, 1]")
        if not 0.0 <= self.beta <= 2.0 or self.beta >= 4.0 - 2.0 * self.alpha:
            raise ValueError(f"estimator beta = {self.beta}: must be in [0, 2] and below "
                             f"4 - 2 alpha = {4.0 - 2.0 * self.alpha} (the stability triangle)")
        if self.meas_period_s < self.dt_s:
            raise ValueError(f"sensor period {self.meas_period_s} s is shorter than the control "
                             f"period {self.dt_s} s")

    def step(self, meas_m: float | None, acc_raw: int | None) -> tuple[float, float, bool]:
        if self.initialised:
            a = 0.0 if acc_raw is None else acc_raw * self.acc_lsb_m_s2 + self.acc_offset_m_s2
            self.z_m += self.v_m_s * self.dt_s + 0.5 * a * self.dt_s * self.dt_s
            self.v_m_s += a * self.dt_s
        if meas_m is not None:
            if not self.initialised:
                self.z_m, self.v_m_s, self.initialised = meas_m, 0.0, True
            else:
                r = meas_m - self.z_m
                self.z_m += self.alpha * r
                self.v_m_s += self.beta / self.meas_period_s * r
        return self.z_m, self.v_m_s, self.initialised
