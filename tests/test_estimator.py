"""The board's depth estimator: the fixed-point firmware (firmware/estimator/depth_est.c via
build/host/libafsmc_io.so) against the float64 reference written from the equations
(afsmc.estimator.AlphaBeta), on the paper's trajectory with a noisy 50 Hz depth sensor and a
noisy accelerometer; and the reference itself against values worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from afsmc.estimator import G, AlphaBeta
from afsmc.firmware import io_lib

ACC_LSB = 9.80665 / 16384          # m/s^2 per count (an IMU at +-2 g)


def fixed_params(alpha: float, beta: float, dt_us: int = 2000, t_us: int = 20000) -> io_lib.EstParams:
    return io_lib.EstParams(round(alpha * 65536), round(beta * 65536), dt_us, t_us,
                            round(ACC_LSB * 1e6 * 65536), round(G * 1e6))


def run_both(alpha: float, beta: float, use_acc: bool, seconds: float = 100.0, seed: int = 3):
    """Both filters on the same quantised words; returns truth and both estimates."""
    rng = np.random.default_rng(seed)
    p = fixed_params(alpha, beta)
    fx = io_lib.Estimator(p)
    # the float filter gets the constants the words stand for (alpha, beta as the Q16 words)
    fl = AlphaBeta(p.alpha_q16 / 65536, p.beta_q16 / 65536, 0.002, 0.02,
                   acc_lsb_m_s2=p.acc_lsb_q16 / 65536 * 1e-6, acc_offset_m_s2=p.acc_offset_um_s2 * 1e-6)
    n = int(seconds / 0.002)
    out = np.zeros((n, 6))
    w = 0.1 * math.pi
    for k in range(n):
        t = k * 0.002
        z = 0.5 * (1 - math.cos(w * t))
        v = 0.5 * w * math.sin(w * t)
        a = 0.5 * w * w * math.cos(w * t)
        meas = None
        if k % 10 == 0:
            meas = int(round((z + rng.normal(0.0, 0.002)) * 1e6))   # um, 2 mm noise
        acc = None
        if use_acc:
            f = a - G + rng.normal(0.0, 0.02)
            acc = int(max(-32768, min(32767, round(f / ACC_LSB))))
        zf, vf, _ = fx.step(meas, acc)
        zr, vr, _ = fl.step(None if meas is None else meas * 1e-6, acc)
        out[k] = (z, v, zf * 1e-6, vf * 1e-6, zr, vr)
    return out, fx


@pytest.mark.parametrize("use_acc", [False, True])
@pytest.mark.parametrize("alpha,beta", [(0.3, 0.04), (0.6, 0.25), (0.1, 0.005)])
def test_fixed_point_estimator_agrees_with_the_float_reference_to_a_micrometre(alpha, beta, use_acc):
    out, fx = run_both(alpha, beta, use_acc)
    dz = np.abs(out[:, 2] - out[:, 4]).max()
    dv = np.abs(out[:, 3] - out[:, 5]).max()
    # outputs are rounded to 1 um and 1 um/s; the state keeps 16 more bits
    assert dz <= 1.0e-6, dz
    assert dv <= 2.0e-6, dv
    assert list(fx.state.sat_events) == [0, 0, 0]


def test_the_accelerometer_lets_slow_gains_estimate_the_rate_several_times_better():
    # measured here (60 s, second half): depth alone, the best of the tried gains gives a
    # rate error of about 7.9 mm/s RMS (alpha 0.3, beta 0.04); with the accelerometer,
    # alpha 0.1, beta 0.005 gives about 1.3 mm/s and 0.5 mm of depth error
    def rms(o, i, j):
        h = len(o) // 2
        return float(np.sqrt(np.mean((o[h:, i] - o[h:, j]) ** 2)))
    best_plain = min(rms(run_both(a, b, use_acc=False, seconds=60)[0], 3, 1)
                     for a, b in ((0.3, 0.04), (0.6, 0.25), (0.1, 0.005)))
    acc, _ = run_both(0.1, 0.005, use_acc=True, seconds=60)
    assert rms(acc, 3, 1) < best_plain / 4, (rms(acc, 3, 1), best_plain)
    assert rms(acc, 2, 0) < 1.0e-3


def test_reference_correction_by_hand():
    # z = 0, v = 0; residual 1 mm with alpha 0.5, beta 0.1, T 20 ms: z = 0.5 mm, v = 5 mm/s;
    # the next prediction adds v dt = 10 um
    f = AlphaBeta(0.5, 0.1, 0.002, 0.02)
    f.step(0.0, None)
    for _ in range(9):
        f.step(None, None)
    z, v, _ = f.step(1e-3, None)
    assert (z, v) == pytest.approx((0.5e-3, 5e-3))
    z, v, _ = f.step(None, None)
    assert z == pytest.approx(0.51e-3)


def test_reference_integrates_a_constant_acceleration_exactly():
    # 1 s at 1 mm/s^2 (accelerometer word 1 at 1 mm/s^2 per count, no offset): v = 1 mm/s,
    # z = a t^2 / 2 = 0.5 mm
    f = AlphaBeta(0.5, 0.1, 0.002, 0.02, acc_lsb_m_s2=1e-3, acc_offset_m_s2=0.0)
    f.step(0.0, None)
    for _ in range(500):
        z, v, _ = f.step(None, 1)
    assert (z, v) == pytest.approx((0.5e-3, 1e-3), rel=1e-9)


@pytest.mark.parametrize("kw,msg", [(dict(alpha=0.0), "alpha"), (dict(alpha=1.2), "alpha"),
                                    (dict(beta=-0.1), "beta"), (dict(alpha=1.0, beta=2.0), "triangle"),
                                    (dict(meas_period_s=0.001), "shorter than the control")])
def test_reference_refuses_bad_gains_naming_them(kw, msg):
    args = dict(alpha=0.3, beta=0.04, dt_s=0.002, meas_period_s=0.02) | kw
    with pytest.raises(ValueError, match=msg):
        AlphaBeta(**args)


@pytest.mark.parametrize("field,value,code", [("alpha_q16", 0, "EST_E_ALPHA"),
                                              ("beta_q16", 131072 + 1, "EST_E_BETA"),
                                              ("dt_us", 50, "EST_E_DT"),
                                              ("meas_period_us", 1000, "EST_E_T"),
                                              ("acc_lsb_q16", 0, "EST_E_ACC_LSB")])
def test_firmware_refuses_bad_estimator_parameters_with_their_code(field, value, code):
    p = fixed_params(0.3, 0.04)
    setattr(p, field, value)
    with pytest.raises(ValueError, match=code):
        io_lib.Estimator(p)


def test_reset_clears_the_state_and_every_saturation_counter_whatever_it_held():
    """est_reset on a state whose bytes are all 0xFF (a board that ran, clamped and is
    re-armed): estimate zero, not initialised, every one of its saturation counters zero."""
    import ctypes

    lib = io_lib.load()
    st = io_lib.EstState.from_buffer_copy(b"\xff" * ctypes.sizeof(io_lib.EstState))
    lib.est_reset(ctypes.byref(st))
    assert (st.z_q16, st.v_q16, st.initialised) == (0, 0, 0)
    assert list(st.sat_events) == [0] * len(st.sat_events)
