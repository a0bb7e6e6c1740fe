"""The thrust output: the board's inverse thrust map (firmware/thrust/thrust_map.c via
build/host/libafsmc_io.so) against the float64 reference (afsmc.thruster.inverse_us) and
against the true curve; the host's thruster models (ideal, first-order, Yoerger) and their
integration with the plant in one RK4; refusal of bad curves."""

from __future__ import annotations

import math

import numpy as np
import pytest

from afsmc.firmware import io_lib
from afsmc.plant import HeavePlant
from afsmc.thruster import (CurveError, Thruster, ThrustCurve, VehicleWithThrusters,
                            board_curve_words, inverse_us)

CURVE = ThrustCurve()


def board_map(count: int = 2, f_min_uN: int = 0) -> io_lib.ThrustMap:
    w = board_curve_words(CURVE)
    return io_lib.ThrustMap(io_lib.thrust_params(w["us_fwd"], w["thrust_fwd_mN"], w["us_rev"],
                                                 w["thrust_rev_mN"], count, f_min_uN))


def expected_us(force_N: float, count: int) -> tuple[float, int]:
    """The reference width and its rounding, ties away from neutral."""
    x = inverse_us(CURVE, force_N, count)
    return x, (math.floor(x + 0.5) if x >= 1500 else math.ceil(x - 0.5))


def test_firmware_map_equals_the_rounded_float_reference_on_a_sweep():
    fw = board_map()
    mismatches = []
    for f in np.linspace(-85.0, 110.0, 40001):
        f = round(float(f), 6)
        us, _ = fw(round(f * 1e6))
        x, want = expected_us(f, 2)
        # the slopes are Q32 words: within dF 2^-33 us (< 0.003 us here) of a tie the
        # rounding may go either way (thrust_map.h's contract)
        if us != want and abs(abs(x - math.floor(x)) - 0.5) > 0.003:
            mismatches.append((f, us, x))
    assert not mismatches, mismatches[:5]


def test_hand_worked_widths():
    fw = board_map()
    # two T200s: 2 x (3.455 + 11.991) / 2 = 15.446 N is the midpoint of 1600..1680 -> 1640
    assert fw(15_446_000) == (1640, 0)
    assert inverse_us(CURVE, 15.446, 2) == pytest.approx(1640.0)
    assert CURVE.thrust(1640) == pytest.approx(7.723)
    # 1 uN either way jumps the dead band; zero is neutral
    assert fw(1)[0] == 1532 and fw(-1)[0] == 1464 and fw(0)[0] == 1500
    # past 2 x 51.5 N the command stays at 1900 and says it saturated
    assert fw(103_000_001) == (1900, 1)


def test_each_map_says_afresh_whether_it_saturated():
    """thr_map writes its whole output: after a saturated command (the caller's output
    struct, reused, holds saturated = 1), a command in the curve, at zero and in the dead band
    reads saturated = 0 again."""
    fw = board_map()
    for u_uN in (15_446_000, 0, 1, -1, -20_000_000):
        assert fw(103_000_001) == (1900, 1)
        assert fw(u_uN)[1] == 0, u_uN


def test_the_map_inverts_the_true_curve_to_half_a_microsecond():
    fw = board_map()
    for f in np.linspace(-80.0, 103.0, 3001):
        us, _ = fw(round(float(f) * 1e6))
        slope = max(abs(CURVE.thrust(us + 1) - CURVE.thrust(us)),
                    abs(CURVE.thrust(us) - CURVE.thrust(us - 1)))  # N per us, one thruster
        # 1/2 us of rounding, plus the slope words' 0.003 us at a tie
        assert abs(2 * CURVE.thrust(us) - f) <= 2 * slope * 0.503 + 1e-9, (f, us)


def test_the_map_is_monotonic_and_skips_the_dead_band():
    fw = board_map()
    widths = [fw(u)[0] for u in range(-90_000_000, 110_000_000, 4999)]
    assert all(b >= a for a, b in zip(widths, widths[1:]))
    assert not [w for w in widths if 1464 < w < 1532 and w != 1500]


def test_f_min_keeps_small_demands_neutral():
    fw = board_map(f_min_uN=200_000)
    assert fw(199_999)[0] == 1500 and fw(-199_999)[0] == 1500
    # 0.1 N per thruster: 1532 + 68 x 0.1 / 3.455 = 1533.97 -> 1534
    assert fw(200_000)[0] == 1534


@pytest.mark.parametrize("change,match", [
    (dict(us_fwd=(1532, 1600, 1600, 1760, 1840, 1900)), "point 2: widths must move away"),
    (dict(n_fwd=(0.0, 3.455, 3.0, 23.941, 38.738, 51.5)), "point 2: thrust must increase"),
    (dict(us_rev=(1510, 1400, 1320, 1240, 1160, 1100)), "wrong side of neutral"),
    (dict(us_fwd=(1532, 1600, 1680, 1760, 1840, 1950)), "outside 1100..1900"),
])
def test_a_bad_curve_is_refused_by_host_and_firmware_naming_the_point(change, match):
    with pytest.raises(CurveError, match=match):
        ThrustCurve(**change)
    bad = dict(us_fwd=CURVE.us_fwd, n_fwd=CURVE.n_fwd, us_rev=CURVE.us_rev, n_rev=CURVE.n_rev) | change
    with pytest.raises(ValueError, match="thr_configure refused: THR_E_"):
        io_lib.ThrustMap(io_lib.thrust_params(bad["us_fwd"], [round(n * 1000) for n in bad["n_fwd"]],
                                              bad["us_rev"], [round(n * 1000) for n in bad["n_rev"]], 2))


def _vehicle(thruster: Thruster) -> VehicleWithThrusters:
    return VehicleWithThrusters(HeavePlant(mass_kg=50.0, drag_coeff=250.0, disturbance=lambda t: 0.0), thruster)


def test_first_order_thruster_follows_its_exponential_in_the_plant_rk4():
    v = _vehicle(Thruster(kind="first-order", tau_s=0.1, count=2))
    target = 2 * CURVE.thrust(1700)
    for k in range(1, 501):
        f = v.step(1700, 0.001)
        assert f == pytest.approx(target * (1 - math.exp(-k * 0.001 / 0.1)), rel=1e-9, abs=1e-12)


def test_yoerger_thruster_settles_on_the_curve():
    v = _vehicle(Thruster(kind="yoerger", count=1))
    forces = [v.step(1900, 0.001) for _ in range(3000)]
    assert forces[-1] == pytest.approx(51.5, rel=1e-4)
    assert all(b >= a - 1e-12 for a, b in zip(forces, forces[1:]))
    assert forces[50] < 0.9 * 51.5          # it lags


def test_ideal_thruster_in_the_joint_rk4_equals_the_plant_with_that_force():
    th = Thruster(kind="ideal", count=2, curve_error=0.9)
    joint = _vehicle(th)
    alone = HeavePlant(mass_kg=50.0, drag_coeff=250.0, disturbance=lambda t: 0.0)
    for k in range(2000):
        us = 1500 + int(300 * math.sin(k * 0.01))
        f = joint.step(us, 0.001)
        assert f == pytest.approx(2 * 0.9 * CURVE.thrust(us), abs=0.0)
        alone.step(f, 0.001)
    assert (joint.plant.z_m, joint.plant.v_m_s) == (alone.z_m, alone.v_m_s)


@pytest.mark.parametrize("kw,match", [(dict(kind="magic"), "one of ideal"), (dict(count=0), "count"),
                                      (dict(tau_s=0.0), "tau_s"), (dict(curve_error=2.0), "curve_error")])
def test_bad_thruster_settings_are_refused_by_name(kw, match):
    with pytest.raises(ValueError, match=match):
        Thruster(**kw)
