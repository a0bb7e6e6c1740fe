"""Exact output words of the firmware core (build/host/libafsmc.so) on inputs whose answers are
worked out by hand here, with exact rational arithmetic (fractions.Fraction), never by the
code under test: clamps in both directions, the rounding of the thrust word at fractional
and tie inputs, the thrust-limit tie, and each saturation counter alone.

Most tests use one parameter set chosen so that every term is exact:
    m^ = 1 kg, c^ = varsigma = 0, mu = 1, eta = 0, delta = 1 N, lambda = 1/s, gamma = 0,
    phi = 1024 um/s (2^18 in um/s Q8: the ratio s/phi is then exact), no thrust limit
    below INT32_MAX uN.
Then, with z~ = z - z_d, z~' = z' - z_d' and D^ = 0:
    s = z~' + z~ (um/s),  K = 1 N,  u = z_d'' - z~' - 10^6 sat(s / 1024)   (uN),
and the step rounds u to nearest with ties towards +infinity (RANGES.md)."""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

import pytest

from afsmc.firmware import FixedController
from afsmc.firmware.convert import RawInput, RawParams

I32_MIN, I32_MAX = -(1 << 31), (1 << 31) - 1
PAPER_CENTRES_Q4 = (-80000, -16000, -8000, 0, 8000, 16000, 80000)
K_UN = 1_000_000
PHI_UM_S = 1024

SIMPLE = RawParams(mass_hat_q16=1 << 16, drag_hat_q36=0, mu_q16=1 << 16, drag_bound_q36=0,
                   delta_uN=K_UN, lambda_q24=1 << 24, eta_q4=0, phi_q4=PHI_UM_S * 16,
                   gamma_q16=0, period_us=2000, centres_q4=PAPER_CENTRES_Q4,
                   thrust_limit_uN=I32_MAX, smoothing=0)
# The paper's case 1 as raw words (tests/test_core_binding.py checks the conversion).
PAPER = RawParams(mass_hat_q16=50 << 16, drag_hat_q36=17179869, mu_q16=1 << 16, drag_bound_q36=0,
                  delta_uN=5_000_000, lambda_q24=10066330, eta_q4=1_600_000, phi_q4=160_000,
                  gamma_q16=150 << 16, period_us=2000, centres_q4=PAPER_CENTRES_Q4,
                  thrust_limit_uN=500_000_000, smoothing=0)


def half_up(q: Fraction) -> int:
    """Round to nearest, ties towards +infinity: floor(q + 1/2)."""
    return math.floor(q + Fraction(1, 2))


def sat(s: Fraction, phi: Fraction = Fraction(PHI_UM_S)) -> Fraction:
    return max(Fraction(-1), min(Fraction(1), s / phi))


def simple_u(zdd: int, ztd: int, zt: int) -> Fraction:
    """u of the SIMPLE parameter set (uN), exact, before rounding and with no clamp hit."""
    return Fraction(zdd - ztd) - K_UN * sat(Fraction(ztd + zt))


def controller(base: RawParams = SIMPLE, **changes) -> FixedController:
    return FixedController.from_raw(dataclasses.replace(base, **changes))


def step(fx: FixedController, depth=0, vel=0, zd=0, zd_dot=0, zdd=0):
    o = fx.step_raw(RawInput(depth, vel, zd, zd_dot, zdd))
    return {f: int(getattr(o, f)) for f in ("thrust_uN", "s_q4", "d_hat_uN", "k_uN", "sat_q30",
                                            "psi_index", "psi_w_q30")}


def only(fx: FixedController, **expected) -> None:
    ev = fx.sat_events()
    want = {n: 0 for n in ev}
    want.update(expected)
    assert ev == want


# ---------------------------------------------------------------- clamps in both directions


def test_paper_depth_error_clamped_at_int32_min_pushes_up_with_plus_K():
    """z = INT32_MIN, z_d = INT32_MAX: z~ clamps to INT32_MIN (not to anything above it), s
    clamps negative, sat = -1 and u = -K sat = +K = m^ mu eta + delta = 5 N + 5 N."""
    fx = controller(PAPER)
    o = step(fx, depth=I32_MIN, zd=I32_MAX)
    assert o["thrust_uN"] == 10_000_000
    assert o["k_uN"] == 10_000_000
    assert o["sat_q30"] == -(1 << 30)
    assert o["s_q4"] == -(1 << 27)                  # INT32_MIN um/s Q8 / 16
    only(fx, ztilde=1, s=1)


def test_paper_depth_error_clamped_at_int32_max_pushes_down_with_minus_K():
    fx = controller(PAPER)
    o = step(fx, depth=I32_MAX, zd=I32_MIN)
    assert o["thrust_uN"] == -10_000_000
    assert o["sat_q30"] == 1 << 30
    assert o["s_q4"] == 1 << 27                     # round((2^31 - 1) / 16), ties up
    only(fx, ztilde=1, s=1)


def test_ztilde_clamped_negative_keeps_its_value_int32_min_exactly():
    """z~ = INT32_MIN (clamped) and z~' = INT32_MAX: s = -1 um/s only if z~ is exactly
    INT32_MIN; one more and s would be 0, one less it cannot be."""
    fx = controller()
    o = step(fx, depth=I32_MIN, zd=I32_MAX, vel=I32_MAX)
    u = simple_u(0, I32_MAX, I32_MIN)               # -(2^31 - 1) + 976.5625
    assert o["thrust_uN"] == half_up(u) == -2147482670
    assert o["s_q4"] == -16                         # -1 um/s in Q4
    assert o["sat_q30"] == -(1 << 20)               # -1/1024
    only(fx, ztilde=1)


def test_ztilde_clamped_positive_keeps_its_value_int32_max_exactly():
    fx = controller()
    o = step(fx, depth=I32_MAX, zd=I32_MIN, vel=I32_MIN)
    # z~ = INT32_MAX, z~' = INT32_MIN: s = -1; m^ a_r = 2^31 uN clamps to 2^47 - 1 Q16, and
    # u = 2^31 - 2^-16 + 976.5625 > INT32_MAX
    assert o["sat_q30"] == -(1 << 20)
    assert o["thrust_uN"] == I32_MAX
    only(fx, ztilde=1, a_r=1, thrust=1)


def test_ztilde_dot_clamped_negative_alone():
    """z~' = INT32_MIN - INT32_MAX clamps to INT32_MIN; z~ = INT32_MAX makes s = -1."""
    fx = controller()
    zdd = -1_000_000_000
    o = step(fx, depth=I32_MAX, vel=I32_MIN, zd_dot=I32_MAX, zdd=zdd)
    assert o["thrust_uN"] == half_up(simple_u(zdd, I32_MIN, I32_MAX)) == 1147484625
    only(fx, ztilde_dot=1)


def test_ztilde_dot_clamped_positive_alone():
    fx = controller()
    zdd = 1_000_000_000
    o = step(fx, depth=I32_MIN, vel=I32_MAX, zd_dot=I32_MIN, zdd=zdd)
    # z~' = INT32_MAX, z~ = INT32_MIN: s = -1
    assert o["thrust_uN"] == half_up(simple_u(zdd, I32_MAX, I32_MIN))
    only(fx, ztilde_dot=1)


# ---------------------------------------------------------------- the thrust word's rounding


@pytest.mark.parametrize("vel", [1, 2, 3, 5, 8, 100, 1023, 1024, 5000, -1, -2, -3, -5, -8, -100,
                                 -1023, -1024, -5000])
@pytest.mark.parametrize("zdd", [0, 7, -7, 123456])
def test_thrust_word_is_the_exact_u_rounded_to_nearest(vel, zdd):
    """u = z_d'' - v - 10^6 v / 1024 has the fractions k/16: never truncated, floored or
    rounded away from zero."""
    fx = controller()
    o = step(fx, vel=vel, zdd=zdd)
    assert o["thrust_uN"] == half_up(simple_u(zdd, vel, 0))
    assert o["sat_q30"] == int(sat(Fraction(vel)) * (1 << 30))
    assert o["k_uN"] == K_UN
    only(fx)


def test_thrust_word_rounding_examples_by_hand():
    fx = controller()
    assert step(fx, vel=1)["thrust_uN"] == -978      # -977.5625
    assert step(fx, vel=-1)["thrust_uN"] == 978      # +977.5625
    assert step(fx, vel=2)["thrust_uN"] == -1955     # -1955.125
    assert step(fx, vel=-2)["thrust_uN"] == 1955     # +1955.125


def test_thrust_word_ties_round_towards_plus_infinity():
    """v = +-8: u = -+8 * (1 + 10^6/1024) = -+7820.5 exactly."""
    fx = controller()
    assert simple_u(0, 8, 0) == Fraction(-15641, 2)
    assert step(fx, vel=8)["thrust_uN"] == -7820     # not -7821 (away from zero)
    assert step(fx, vel=-8)["thrust_uN"] == 7821     # not 7820 (towards zero)


@pytest.mark.parametrize("lam_extra,depth,vel", [(1, 1, 0), (1, 1, -1), (1, -1, 0), (3, 1, 0),
                                                (1, 3, 0), (1, 5, -2), (7, -3, 2)])
def test_sat_keeps_the_last_q24_bit_of_s_when_phi_is_below_128_um_s(lam_extra, depth, vel):
    """phi = 64 um/s (2^14 in um/s Q8): the ratio's position keeps all 16 bits of s's Q24
    residual e. lambda = 1 + k 2^-24 makes s = z~' + z~ + k z~ 2^-24 um/s, so
    sat(s / phi) 2^30 = (z~' + z~ + k z~ 2^-24) 2^24 is a whole number, its last bit that of
    e (k z~ odd here)."""
    fx = controller(phi_q4=64 * 16, lambda_q24=(1 << 24) + lam_extra)
    o = step(fx, depth=depth, vel=vel)
    s = Fraction(vel + depth) + Fraction(lam_extra * depth, 1 << 24)
    assert abs(s) < 64
    assert o["sat_q30"] == s / 64 * (1 << 30) == (vel + depth) * (1 << 24) + lam_extra * depth
    only(fx)


def test_s_word_rounds_to_q4_with_ties_up():
    """s (um/s Q8 inside) out as Q4: 0.5 um/s -> 8 LSB Q4 exactly; the lambda z~ part of s
    with lambda = 1 + 2^-24 has fractions: s = z~ (1 + 2^-24) um/s."""
    fx = controller(lambda_q24=(1 << 24) + 1)
    for zt in (1, 100, 2**20, -1, -100, -(2**20), 3 * 2**19, -(3 * 2**19)):
        o = step(fx, depth=zt)
        s = Fraction(zt) * (1 + Fraction(1, 1 << 24))
        assert o["s_q4"] == half_up(s * 16), zt


# ---------------------------------------------------------------- the thrust-limit tie


def test_thrust_limit_tie_above_is_clamped_and_counted():
    """u = +7820.5 rounds to 7821 > L = 7820: the limit, one thrust event."""
    fx = controller(thrust_limit_uN=7820)
    assert step(fx, vel=-8)["thrust_uN"] == 7820
    only(fx, thrust=1)


def test_thrust_just_at_the_limit_after_rounding_is_not_counted():
    fx = controller(thrust_limit_uN=7821)
    assert step(fx, vel=-8)["thrust_uN"] == 7821     # 7820.5 -> 7821 = L: not clamped
    fx = controller(thrust_limit_uN=7820)
    assert step(fx, vel=8)["thrust_uN"] == -7820     # -7820.5 -> -7820 = -L: not clamped
    only(fx)


def test_thrust_limit_tie_below_is_clamped_and_counted():
    fx = controller(thrust_limit_uN=7819)
    assert step(fx, vel=8)["thrust_uN"] == -7819     # -7820.5 -> -7820 < -L
    only(fx, thrust=1)


@pytest.mark.parametrize("limit,vel,want,clamped", [
    (977, -1, 977, 1), (978, -1, 978, 0), (979, -1, 978, 0),
    (977, 1, -977, 1), (978, 1, -978, 0), (979, 1, -978, 0),
])
def test_thrust_limit_on_both_sides_of_a_fractional_u(limit, vel, want, clamped):
    fx = controller(thrust_limit_uN=limit)
    assert step(fx, vel=vel)["thrust_uN"] == want    # u = -+977.5625
    only(fx, thrust=clamped)


# ---------------------------------------------------------------- one counter at a time


@pytest.mark.parametrize("zt", [8388607, -8388608])
def test_s_at_the_edge_of_its_range_is_not_clamped(zt):
    """s in um/s Q8 holds [-2^23, 2^23 - 2^-8] um/s."""
    fx = controller()
    o = step(fx, depth=zt)
    assert o["thrust_uN"] == (-K_UN if zt > 0 else K_UN)
    assert o["s_q4"] == zt * 16
    only(fx)


@pytest.mark.parametrize("zt", [8388608, -8388609, I32_MAX, -(1 << 30)])
def test_s_beyond_its_range_is_clamped_alone_and_the_thrust_unchanged(zt):
    fx = controller()
    o = step(fx, depth=zt)
    assert o["thrust_uN"] == (-K_UN if zt > 0 else K_UN)
    assert o["s_q4"] == (1 << 27 if zt > 0 else -(1 << 27))
    only(fx, s=1)


def test_a_r_clamped_alone():
    """z_d'' = INT32_MAX, z~' = -1: m^ a_r = 2^31 uN = 2^47 Q16 is clamped to 2^47 - 1; s =
    -1 + 2000 > phi gives -K; u = 2^31 - 2^-16 - 10^6 -> 2146483648."""
    fx = controller()
    o = step(fx, depth=2000, vel=-1, zdd=I32_MAX)
    assert o["thrust_uN"] == half_up(Fraction((1 << 47) - 1, 1 << 16) - K_UN) == 2146483648
    only(fx, a_r=1)


def test_a_r_clamped_negative_alone():
    fx = controller()
    o = step(fx, depth=-2000, vel=1, zdd=I32_MIN)
    # m^ a_r = -2^31 - 1 uN -> -2^47 Q16; s = 1 - 2000 < -phi: +K
    assert o["thrust_uN"] == -(1 << 31) + K_UN
    only(fx, a_r=1)


def test_drag_clamped_alone():
    """c^ = 2^30 Q36 = 2^-6 uN s^2/um^2: c^ z'|z'| = -(370728^2)/64 uN is past -2^31 uN and
    clamps to -2^47 Q16 = -2^31 uN; z~' = 0 and z~ = -2000 (s < -phi) give +K."""
    fx = controller(drag_hat_q36=1 << 30)
    v = -370728
    assert Fraction(v * abs(v), 64) < I32_MIN
    o = step(fx, depth=-2000, vel=v, zd_dot=v)
    assert o["thrust_uN"] == I32_MIN + K_UN
    only(fx, drag=1)


def test_drag_just_below_its_clamp_is_exact():
    fx = controller(drag_hat_q36=1 << 30)
    v = 370727                                       # 370727^2 / 64 < 2^31
    o = step(fx, depth=2000, vel=v, zd_dot=v)
    assert o["thrust_uN"] == half_up(Fraction(v * v, 64) - K_UN)
    only(fx)


@pytest.mark.parametrize("vel", [(1 << 18) + 1, (1 << 18) + 3, (1 << 19) + 1, -((1 << 18) + 1)])
def test_drag_coefficient_rounds_its_tie_up_on_the_clamped_drag_path(vel):
    """varsigma near its maximum clamps the K drag product from |z'| = 2^18 um/s on, so the
    step takes its clamped drag path there; c^ = 2^-17 uN s^2/um^2 (2^19 in Q36) makes
    c^ |z'| / 2^20 a tie at every odd |z'|, which rounds up: coef = (|z'| + 1) / 2 uN s/um Q16.
    With z~ = z~' = 0 (s = 0) and m^ = 1, u = c^ |z'| z' exactly, rounded to the uN."""
    fx = controller(drag_hat_q36=1 << 19, drag_bound_q36=(1 << 31) - 1)
    o = step(fx, vel=vel, zd_dot=vel)
    coef_q16 = half_up(Fraction((1 << 19) * abs(vel), 1 << 20))
    assert coef_q16 == (abs(vel) + 1) // 2
    assert o["thrust_uN"] == half_up(Fraction(coef_q16 * vel, 1 << 16))
    assert o["s_q4"] == 0 and o["k_uN"] == I32_MAX
    only(fx, drag=1, K=1)


def test_K_clamped_alone():
    """mu = 2 with m^ = 1 kg: K = delta + m^ (mu - 1) |a_r| = 1 N + (2^31 - 1) uN >= 2^31 uN
    clamps to INT32_MAX; s = 0 so u = m^ a_r = INT32_MAX, exactly at the limit (not clamped)."""
    fx = controller(mu_q16=2 << 16)
    o = step(fx, zdd=I32_MAX)
    assert o["k_uN"] == I32_MAX
    assert o["thrust_uN"] == I32_MAX
    assert o["sat_q30"] == 0
    only(fx, K=1)


def test_K_just_below_its_clamp_is_exact():
    fx = controller(mu_q16=2 << 16)
    zdd = I32_MAX - K_UN
    o = step(fx, zdd=zdd)
    assert o["k_uN"] == K_UN + zdd == I32_MAX      # 2^31 - 1: the last value that fits
    only(fx)


def test_dhat_adaptation_clamped_alone():
    """gamma dt = 2147483392 uN/(um/s) Q24 (gamma_q16 = 2^23 - 1, dt = 1 s) and s =
    8388607 um/s (on the right shoulder): each step takes g s = (2^31 - 256)^2 uN Q32 from
    D^_6; the second step would pass -2^62 and is clamped there. z_d'' = INT32_MAX keeps u
    inside the thrust range."""
    g = ((1 << 23) - 1) * 256
    fx = controller(gamma_q16=(1 << 23) - 1, period_us=1_000_000)
    zt, zdd = 8388607, I32_MAX
    s_q8 = zt * 256
    o1 = step(fx, depth=zt, zdd=zdd)
    assert o1["thrust_uN"] == zdd - K_UN and o1["d_hat_uN"] == 0
    assert fx._state.d_hat_q32[6] == -g * s_q8
    only(fx)
    o2 = step(fx, depth=zt, zdd=zdd)
    d_hat = half_up(Fraction(-g * s_q8, 1 << 32))   # the D^ of before the update
    assert o2["d_hat_uN"] == d_hat == -1073741568
    assert o2["k_uN"] == K_UN - d_hat
    assert o2["thrust_uN"] == zdd + d_hat - (K_UN - d_hat) == -999489
    assert fx._state.d_hat_q32[6] == -(1 << 62)
    only(fx, dhat_adapt=1)


def test_counters_count_each_event_and_keep_counting():
    fx = controller()
    for n in range(1, 4):
        step(fx, depth=I32_MIN, zd=I32_MAX, vel=I32_MAX)
        only(fx, ztilde=n)
    assert fx.steps == 3


def test_a_clamped_m_a_r_cancelled_by_the_opposite_drag_clamp_keeps_its_last_lsb():
    """m^ a_r clamps at 2^47 - 1 (uN Q16) and c^ z'|z'| at -2^47: together -2^-16 uN, which
    shows in the thrust word only when the rest of u sits exactly on a rounding half. With
    m^ = 2 kg, z_d'' = INT32_MAX (m^ a_r about 4295 N) and z' = -2000 m/s (c^ = 2^-17 uN s^2/um^2:
    drag far past its clamp), z_d' = z' + 512 um/s so that s = z~' = -512 um/s and sat = -1/2
    exactly; K = delta = 1000001 uN (odd), D^ = 0. Then
        u = (2^47 - 1 - 2^47) / 2^16 + 1000001 / 2 = 500000.5 - 2^-16  ->  500000,
    where a clamp one LSB off (2^47) would give exactly 500000.5 -> 500001."""
    fx = controller(mass_hat_q16=2 << 16, drag_hat_q36=1 << 19, delta_uN=1_000_001)
    vel = -2_000_000_000
    o = step(fx, vel=vel, zd_dot=vel + 512, zdd=I32_MAX)
    assert o["sat_q30"] == -(1 << 29) and o["k_uN"] == 1_000_001 and o["d_hat_uN"] == 0
    u = Fraction((1 << 47) - 1 - (1 << 47), 1 << 16) + Fraction(1_000_001, 2)
    assert o["thrust_uN"] == half_up(u) == 500_000
    only(fx, a_r=1, drag=1)


@pytest.mark.parametrize("vel, zd_dot, depth, zdd, clamp_q16, sat, frac, want", [
    # z~' = -1: m^ a_r = 2^31 uN = 2^47 Q16, clamped to 2^47 - 1; s = 1999 um/s: sat = +1
    (32769, 32770, 2000, I32_MAX, (1 << 47) - 1, 1, Fraction(1, 2), 2146483649),
    (32768, 32769, 2000, I32_MAX, (1 << 47) - 1, 1, Fraction(1, 2) - Fraction(1, 1 << 16),
     2146483648),
    # z~' = +1: m^ a_r = -2^31 - 1 uN, clamped to -2^47; s = -1999 um/s: sat = -1
    (32768, 32767, -2000, I32_MIN, -(1 << 47), -1, Fraction(1, 2), -2146483647),
    (32767, 32766, -2000, I32_MIN, -(1 << 47), -1, Fraction(1, 2) - Fraction(1, 1 << 16),
     -2146483648),
], ids=["above-on-the-half", "above-one-lsb-under", "below-on-the-half", "below-one-lsb-under"])
def test_m_a_r_clamps_to_exactly_2_47_minus_1_and_minus_2_47_seen_at_a_rounding_half(
        vel, zd_dot, depth, zdd, clamp_q16, sat, frac, want):
    """The clamped m^ a_r's last Q16 bit, on each side: c^ = 32 Q36 (2^-31 uN s^2/um^2)
    gives the drag coefficient round(32 |z'| / 2^20) = 1 (uN s/um Q16) for |z'| in 32767..32769
    (no clamp there), so c^ z'|z'| = z' 2^-16 uN. With the clamp at 2^47 - 1 (resp. -2^47),
    u = +-2^31 -+ K plus a fraction exactly 1/2 (which rounds up: a clamp one Q16 LSB lower
    would round down) or 1/2 - 2^-16 (which rounds down: one LSB higher would round up).
    K = delta = 1 N, D^ = 0."""
    fx = controller(drag_hat_q36=32)
    o = step(fx, depth=depth, vel=vel, zd_dot=zd_dot, zdd=zdd)
    coef_q16 = half_up(Fraction(32 * abs(vel), 1 << 20))
    assert coef_q16 == 1
    u = Fraction(clamp_q16, 1 << 16) + Fraction(coef_q16 * vel, 1 << 16) - K_UN * sat
    assert u - math.floor(u) == frac
    assert o["sat_q30"] == sat << 30 and o["k_uN"] == K_UN and o["d_hat_uN"] == 0
    assert o["thrust_uN"] == half_up(u) == want
    only(fx, a_r=1)


@pytest.mark.parametrize("s_um_s, start, end, clamped", [
    # s on the left shoulder (cell 0, w = 0): D^_0 += 2^29 (g = 256, s = -2^21 Q8)
    (-8192, (1 << 62) - (1 << 32) - (1 << 29), (1 << 62) - (1 << 32), False),
    (-8192, (1 << 62) - 1 - (1 << 29), (1 << 62) - 1, False),
    (-8192, (1 << 62) - (1 << 29), (1 << 62) - 1, True),
    # s on the right shoulder (cell 5, w = 1): D^_6 -= 2^29
    (8192, -(1 << 62) + (1 << 29), -(1 << 62), False),
    (8192, -(1 << 62) + (1 << 29) - 1, -(1 << 62), True),
], ids=["2^62-2^32", "2^62-1", "2^62", "-2^62", "-2^62-1"])
def test_dhat_keeps_every_value_of_its_range_and_clamps_from_one_beyond(
        s_um_s, start, end, clamped):
    """D^ (uN Q32) stays in [-2^62, 2^62): an adapted element just inside it, at either end
    (2^62 - 2^32, whose high word 2^30 - 1 is the last below 2^30, and 2^62 - 1; -2^62) is kept
    and not counted, and one LSB beyond it is clamped to the end and counted. D^ is placed
    beside the end, then one step adapts it by exactly 2^29: gamma_q16 = 1 and dt = 1 s give
    gamma dt = 256 (Q24), times s = -+8192 um/s (Q8 -+2^21), on a shoulder (w = 0 or 1) so that
    the whole increment goes to one element. z_d'' = -+INT32_MAX keeps u inside its range:
    u = z_d'' + d^ - K sat with K = 1 N + |d^|, d^ = round(start / 2^32)."""
    fx = controller(gamma_q16=1, period_us=1_000_000)
    r = 0 if s_um_s < 0 else 6
    fx._state.d_hat_q32[r] = start
    zdd = I32_MIN if s_um_s < 0 else I32_MAX
    o = step(fx, depth=s_um_s, zdd=zdd)
    adapted = start - 256 * (s_um_s * 256)           # D^ - gamma dt s Psi, exact
    assert end == min(max(adapted, -(1 << 62)), (1 << 62) - 1)
    assert clamped == (adapted != end)
    d_hat = half_up(Fraction(start, 1 << 32))
    assert o["d_hat_uN"] == d_hat and o["k_uN"] == K_UN + abs(d_hat)
    sat = 1 if s_um_s > 0 else -1
    assert o["thrust_uN"] == half_up(zdd + d_hat - (K_UN + abs(d_hat)) * sat)
    assert list(fx._state.d_hat_q32) == [end if k == r else 0 for k in range(7)]
    if clamped:
        only(fx, dhat_adapt=1)
    else:
        only(fx)
