"""The loop's parts on arrays of runs, for afsmc.campaign.batch: d(t), the plant's RK4, the
float reference and the firmware controllers. Each is its single-run original
(afsmc.disturbance, afsmc.plant, afsmc.reference, afsmc.firmware) with the same float64
operations in the same order, element by element. The C kernel (afsmc.campaign.kernel) runs
the same loop from these objects' arrays (their parameters, D^, the firmware's state); the
numpy steps here are its reference (AFSMC_CAMPAIGN_KERNEL=numpy) and its fallback."""

from __future__ import annotations

import ctypes
import math
from collections.abc import Sequence

import numpy as np

from afsmc.scenario import ConstantDisturbance, Scenario, SineDisturbance, StepDisturbance

UM = 1e6                   # afsmc.firmware.convert.UM
INT32_MIN = float(-(1 << 31))
INT32_MAX = float((1 << 31) - 1)


class DisturbanceBatch:
    """d(t) of every run at a vector of times: afsmc.disturbance.Disturbance's sum, in its
    order (constants, sines, steps), on arrays."""

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        comps = [s.disturbance for s in scenarios]
        self.constant = np.array([sum(c.value_N for c in cs if isinstance(c, ConstantDisturbance))
                                  for cs in comps], dtype=float)
        sines = [[c for c in cs if isinstance(c, SineDisturbance)] for cs in comps]
        steps = [[c for c in cs if isinstance(c, StepDisturbance)] for cs in comps]
        self.sines = [(np.array([r[j].amplitude_N for r in sines]),
                       np.array([2.0 * math.pi * r[j].frequency_hz for r in sines]),
                       np.array([r[j].phase_rad for r in sines])) for j in range(len(sines[0]))]
        self.steps = [(np.array([r[j].time_s for r in steps]),
                       np.array([r[j].amplitude_N for r in steps])) for j in range(len(steps[0]))]

    def at(self, t: np.ndarray) -> np.ndarray:
        """(len(t), N): d of run i at t[k]."""
        tt = t[:, None]
        d = np.broadcast_to(self.constant, (t.size, self.constant.size)).copy()
        for amp, w, ph in self.sines:
            d += amp * np.sin(w * tt + ph)
        for t0, amp in self.steps:
            d += np.where(tt >= t0, amp, 0.0)
        return d


class FloatBatch:
    """afsmc.reference.FloatController on arrays: each run its own parameters."""

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        ps = [s.controller for s in scenarios]
        arr = lambda f: np.array([f(p) for p in ps], dtype=float)  # noqa: E731
        self.lam = arr(lambda p: p.lambda_)
        self.k0 = arr(lambda p: p.mass_hat_kg * p.mu * p.eta)
        self.drag_bound = arr(lambda p: p.drag_bound)
        self.delta = arr(lambda p: p.delta_N)
        self.m_mu1 = arr(lambda p: p.mass_hat_kg * (p.mu - 1.0))
        self.drag_hat = arr(lambda p: p.drag_hat)
        self.m_hat = arr(lambda p: p.mass_hat_kg)
        self.phi = arr(lambda p: p.phi)
        self.gamma = arr(lambda p: p.gamma)
        self.dt = scenarios[0].sim.control_dt_s
        self.centers = np.array([p.centers for p in ps], dtype=float)
        n, m = self.centers.shape
        # the usual campaign shares one set of centres: one searchsorted instead of an
        # (N, sets) comparison
        self.shared = bool((self.centers == self.centers[0]).all())
        self.c1 = self.centers[0].copy()
        self.D = np.zeros((n, m))
        self.Dflat = self.D.reshape(-1)          # a view: D^ of run i, set r at i * m + r
        self.base = np.arange(n) * m
        self.rows = np.arange(n)
        self.last = m - 1

    def step(self, z: np.ndarray, v: np.ndarray, zd: float, zd_dot: float,
             zd_ddot: float) -> tuple[np.ndarray, np.ndarray]:
        e = z - zd
        e_dot = v - zd_dot
        s = e_dot + self.lam * e
        # memberships (reference.memberships): at most two sets, r and r + 1, are non-zero
        # and every other term of D^ . Psi and of the update is an exact zero
        if self.shared:
            c = self.c1
            r = np.searchsorted(c, s, side="right")        # the number of centres <= s
            r -= 1
            np.maximum(r, 0, out=r)
            np.minimum(r, self.last - 1, out=r)
            lo = c.take(r)
            hi = c.take(r + 1)
            left = s <= c[0]
            right = s >= c[self.last]
        else:
            c = self.centers
            r = np.count_nonzero(s[:, None] >= c, axis=1) - 1
            np.maximum(r, 0, out=r)
            np.minimum(r, self.last - 1, out=r)
            lo = c[self.rows, r]
            hi = c[self.rows, r + 1]
            left = s <= c[:, 0]
            right = s >= c[:, self.last]
        w_lo = (hi - s) / (hi - lo)
        w_hi = 1.0 - w_lo
        # the shoulders: (1, 0) left of the first centre, (0, 1) right of the last
        np.copyto(w_lo, 1.0, where=left)
        np.copyto(w_lo, 0.0, where=right)
        np.copyto(w_hi, 0.0, where=left)
        np.copyto(w_hi, 1.0, where=right)
        i_lo = self.base + r
        i_hi = i_lo + 1
        d_lo = self.Dflat.take(i_lo)
        d_hi = self.Dflat.take(i_hi)
        d_hat = d_lo * w_lo + d_hi * w_hi
        a_r = zd_ddot - self.lam * e_dot
        K = (self.k0 + self.drag_bound * v * v + self.delta + np.abs(d_hat)
             + self.m_mu1 * np.abs(a_r))
        # sat = max(-1, min(1, s / phi))
        sat = s / self.phi
        np.minimum(sat, 1.0, out=sat)
        np.maximum(sat, -1.0, out=sat)
        u = self.drag_hat * v * np.abs(v) + d_hat + self.m_hat * a_r - K * sat
        # gamma = 0 (SMC): g = 0 and D^ - 0 = D^ exactly, as the single run's skipped update
        g = self.gamma * s * self.dt
        self.Dflat.put(i_lo, d_lo - g * w_lo)
        self.Dflat.put(i_hi, d_hi - g * w_hi)
        return u, d_hat


class FixedBatch:
    """N firmware controllers (build/host/libafsmc.so), one afsmc_step_n per control step."""

    def __init__(self, scenarios: Sequence[Scenario]) -> None:
        from afsmc.firmware import convert, lib
        from afsmc.firmware.controller import ConfigureError

        self._lib = lib.load()
        n = len(scenarios)
        self.n = n
        self.cfg = (lib.Config * n)()
        self.state = (lib.State * n)()
        self.refused: dict[int, str] = {}
        done: dict[tuple, int] = {}      # a sample's runs share their configuration
        for i, s in enumerate(scenarios):
            key = (s.controller, s.sim.control_rate_hz)
            if key in done:
                j = done[key]
                if j in self.refused:
                    self.refused[i] = self.refused[j]
                else:
                    ctypes.memmove(ctypes.byref(self.cfg[i]), ctypes.byref(self.cfg[j]),
                                   ctypes.sizeof(lib.Config))
                self._lib.afsmc_reset(ctypes.byref(self.state[i]))
                continue
            done[key] = i
            try:
                raw = convert.to_raw_params(s.controller, s.sim.control_rate_hz)
                p = lib.Params()
                for f, _ in lib.Params._fields_:
                    if f == "centres_q4":
                        for k, c in enumerate(raw.centres_q4):
                            p.centres_q4[k] = c
                    else:
                        setattr(p, f, getattr(raw, f))
                code = self._lib.afsmc_configure(ctypes.byref(self.cfg[i]), ctypes.byref(p))
                if code != 0:
                    raise ConfigureError(code)
            except convert.ConversionError as exc:
                # a refused configuration is that run's error; its slot keeps a zeroed config
                # copied from a good one below, so the batch call stays valid
                self.refused[i] = str(exc)
            self._lib.afsmc_reset(ctypes.byref(self.state[i]))
        good = next((i for i in range(n) if i not in self.refused), None)
        for i in self.refused:
            if good is not None:
                ctypes.memmove(ctypes.byref(self.cfg[i]), ctypes.byref(self.cfg[good]),
                               ctypes.sizeof(lib.Config))
        self.inp = np.zeros((n, 5), dtype=np.int32)
        self.out = np.zeros((n, 7), dtype=np.int32)
        self._args = (ctypes.addressof(self.cfg), ctypes.addressof(self.state),
                      self.inp.ctypes.data, self.out.ctypes.data, n)
        self._quant = convert.quantise

    @staticmethod
    def _words(x: np.ndarray, out: np.ndarray) -> None:
        """convert.quantise on an array, into the int32 column `out`: round half away from
        zero of x * 1e6, saturated to int32 (NaN only in a run that has diverged, whose words
        no longer matter)."""
        y = x * UM
        r = np.abs(y)
        r += 0.5
        np.floor(r, out=r)
        np.copysign(r, y, out=r)
        np.minimum(r, INT32_MAX, out=r)
        np.maximum(r, INT32_MIN, out=r)
        out[...] = r

    def reference_words(self, refs: Sequence[tuple[float, float, float]]) -> np.ndarray:
        """The z_d, z_d', z_d'' words of each step of a chunk (the same for every run)."""
        q = self._quant
        return np.array([(q(a, UM), q(b, UM), q(c, UM)) for a, b, c in refs], dtype=np.int32)

    def step(self, z: np.ndarray, v: np.ndarray,
             ref_words: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        self._words(z, self.inp[:, 0])
        self._words(v, self.inp[:, 1])
        self.inp[:, 2:] = ref_words
        self._lib.afsmc_step_n(*self._args)
        raw = self.out[:, 0]
        return raw / UM, self.out[:, 2] / UM, raw


class Plant:
    """afsmc.plant.rk4_step of (z, v)' = (v, (u - c v|v| - d(t)) / m) for N runs at once: the
    same operations in the same order as HeavePlant (the z stages, which the derivative
    ignores, are left out), into preallocated buffers (numpy's per-call cost, not the
    arithmetic, dominates at these sizes)."""

    def __init__(self, mass: np.ndarray, drag: np.ndarray, z: np.ndarray, v: np.ndarray,
                 h: float) -> None:
        n = mass.size
        self.m, self.c, self.h = mass, drag, h
        self.X = np.array([z, v], dtype=float)          # [z; v]
        self.K = np.empty((4, 2, n))                     # [v_j; a_j] per RK4 stage
        self._k = [(self.K[j, 0], self.K[j, 1]) for j in range(4)]
        self._t1, self._t2, self._s = np.empty(n), np.empty(2 * n).reshape(2, n), np.empty((2, n))

    def _accel(self, v: np.ndarray, u: np.ndarray, d: np.ndarray, out: np.ndarray) -> None:
        # (u - c * v * abs(v) - d) / m, left to right
        np.abs(v, out=self._t1)
        np.multiply(self.c, v, out=out)
        out *= self._t1
        np.subtract(u, out, out=out)
        out -= d
        out /= self.m

    def step(self, u: np.ndarray, d0: np.ndarray, dm: np.ndarray, d1: np.ndarray) -> None:
        h = self.h
        hh = 0.5 * h
        v = self.X[1]
        (v1, a1), (v2, a2), (v3, a3), (v4, a4) = self._k
        np.copyto(v1, v)
        self._accel(v, u, d0, a1)
        for (vp, ap), (vj, aj), cj, dj in (((v1, a1), (v2, a2), hh, dm),
                                           ((v2, a2), (v3, a3), hh, dm),
                                           ((v3, a3), (v4, a4), h, d1)):
            np.multiply(cj, ap, out=vj)
            np.add(v, vj, out=vj)
            self._accel(vj, u, dj, aj)
        # X + h/6 * (K1 + 2 K2 + 2 K3 + K4), z and v rows at once
        K, s, t = self.K, self._s, self._t2
        np.multiply(2.0, K[1], out=s)
        np.add(K[0], s, out=s)
        np.multiply(2.0, K[2], out=t)
        s += t
        s += K[3]
        s *= h / 6.0
        self.X += s
