"""The plant integrator and the disturbance model."""

from __future__ import annotations

import math

import pytest

from afsmc.disturbance import Disturbance
from afsmc.plant import HeavePlant
from afsmc.scenario import (ConstantDisturbance, NoiseDisturbance, SineDisturbance,
                            StepDisturbance)

M, C, V0 = 50.0, 250.0, 2.0


def exact_coast(t: float) -> tuple[float, float]:
    # m v' = -c v|v| with v > 0, u = d = 0: v = v0 / (1 + c v0 t / m), z = (m/c) ln(1 + c v0 t / m)
    a = 1.0 + C * V0 * t / M
    return (M / C) * math.log(a), V0 / a


def coast_error(h: float, t_end: float = 1.0) -> float:
    p = HeavePlant(M, C, lambda t: 0.0, z_m=0.0, v_m_s=V0)
    for _ in range(int(round(t_end / h))):
        p.step(0.0, h)
    z, v = exact_coast(t_end)
    return max(abs(p.z_m - z), abs(p.v_m_s - v))


def test_rk4_is_fourth_order_on_quadratic_drag_coast():
    e1, e2, e3 = coast_error(0.004), coast_error(0.002), coast_error(0.001)
    assert 13.0 < e1 / e2 < 19.0, e1 / e2
    assert 13.0 < e2 / e3 < 19.0, e2 / e3


def test_rk4_evaluates_disturbance_at_stage_times():
    # z'' = -d(t)/m with d = sin(t): exact z = (sin t - t)/m; a zero-order-held d would be first order.
    d = Disturbance([SineDisturbance(1.0, 1.0 / (2 * math.pi), 0.0)], 2.0, 0.01)
    errs = []
    for h in (0.02, 0.01):
        p = HeavePlant(1.0, 0.0, d)
        for _ in range(int(round(1.0 / h))):
            p.step(0.0, h)
        errs.append(abs(p.z_m - (math.sin(1.0) - 1.0)))
    assert errs[0] / errs[1] > 13.0


def test_plant_time_does_not_drift_over_a_long_run():
    p = HeavePlant(M, C, lambda t: 0.0)
    for _ in range(100_000):
        p.step(0.0, 0.001)
    assert p.t_s == 100.0


def test_disturbance_sums_its_components():
    d = Disturbance([SineDisturbance(5.0, 0.1, 0.0), StepDisturbance(2.0, 1.5),
                     ConstantDisturbance(-0.5)], 10.0, 0.001)
    assert d(0.0) == pytest.approx(-0.5)
    assert d(2.5) == pytest.approx(5.0 * math.sin(2 * math.pi * 0.1 * 2.5) + 1.5 - 0.5)


def test_noise_disturbance_is_reproducible_from_its_seed_and_has_its_std():
    comp = NoiseDisturbance(std_N=2.0, cutoff_hz=5.0, seed=7)
    a = Disturbance([comp], 50.0, 0.001)
    b = Disturbance([comp], 50.0, 0.001)
    samples = [a(k * 0.01) for k in range(5000)]
    assert samples == [b(k * 0.01) for k in range(5000)]
    std = math.sqrt(sum(x * x for x in samples) / len(samples))
    assert 1.6 < std < 2.4
