"""afsmc_configure at the edges of every check (firmware/RANGES.md "Parameters" and
"Derived at configure time"): each raw parameter at its bound and one beyond it, each
derived constant at the last value that fits and the first that does not, and the derived
constants themselves, computed here with exact integer arithmetic from the formulas of
RANGES.md (never read back from the code under test as the expectation)."""

from __future__ import annotations

import ctypes
import dataclasses

import pytest

from afsmc.firmware import ConfigureError, FixedController
from afsmc.firmware import lib
from afsmc.firmware.convert import RawInput, RawParams

I32_MIN, I32_MAX = -(1 << 31), (1 << 31) - 1
PAPER = RawParams(mass_hat_q16=50 << 16, drag_hat_q36=17179869, mu_q16=1 << 16, drag_bound_q36=0,
                  delta_uN=5_000_000, lambda_q24=10066330, eta_q4=1_600_000, phi_q4=160_000,
                  gamma_q16=150 << 16, period_us=2000,
                  centres_q4=(-80000, -16000, -8000, 0, 8000, 16000, 80000),
                  thrust_limit_uN=500_000_000, smoothing=0)
# the smallest of everything: no derived constant near a bound
TINY = dataclasses.replace(PAPER, mass_hat_q16=1 << 16, mu_q16=1 << 16, lambda_q24=1 << 24,
                           eta_q4=0, delta_uN=0, gamma_q16=0)


def rnd(num: int, den: int) -> int:
    """round(num / den) for num >= 0, ties up."""
    return (2 * num + den) // (2 * den)


def status(p: RawParams) -> str:
    try:
        FixedController.from_raw(p)
    except ConfigureError as exc:
        return exc.status
    return "AFSMC_OK"


def config(p: RawParams) -> lib.Config:
    return FixedController.from_raw(p)._cfg


def centres(**at) -> tuple[int, ...]:
    c = list(PAPER.centres_q4)
    for k, v in at.items():
        c[int(k[1:])] = v
    return tuple(c)


@pytest.mark.parametrize("changes,want", [
    ({"mass_hat_q16": 0}, "AFSMC_ERR_MASS"), ({"mass_hat_q16": -1}, "AFSMC_ERR_MASS"),
    ({"mass_hat_q16": 1}, "AFSMC_OK"),
    ({"drag_hat_q36": -1}, "AFSMC_ERR_DRAG_HAT"), ({"drag_hat_q36": 0}, "AFSMC_OK"),
    ({"drag_hat_q36": I32_MAX}, "AFSMC_OK"),
    ({"mu_q16": 65535}, "AFSMC_ERR_MU"), ({"mu_q16": 65536}, "AFSMC_OK"),
    ({"drag_bound_q36": -1}, "AFSMC_ERR_DRAG_BOUND"), ({"drag_bound_q36": 0}, "AFSMC_OK"),
    ({"delta_uN": -1}, "AFSMC_ERR_DELTA"), ({"delta_uN": 0}, "AFSMC_OK"),
    ({"lambda_q24": 0}, "AFSMC_ERR_LAMBDA"), ({"lambda_q24": -5}, "AFSMC_ERR_LAMBDA"),
    ({"lambda_q24": 1}, "AFSMC_OK"),
    ({"eta_q4": -1}, "AFSMC_ERR_ETA"), ({"eta_q4": 0}, "AFSMC_OK"),
    ({"phi_q4": 0}, "AFSMC_ERR_PHI"), ({"phi_q4": -1}, "AFSMC_ERR_PHI"), ({"phi_q4": 1}, "AFSMC_OK"),
    ({"gamma_q16": -1}, "AFSMC_ERR_GAMMA"), ({"gamma_q16": 0}, "AFSMC_OK"),
    ({"period_us": 0}, "AFSMC_ERR_PERIOD"), ({"period_us": 1}, "AFSMC_OK"),
    ({"period_us": 1_000_000, "gamma_q16": 0}, "AFSMC_OK"),
    ({"period_us": 1_000_001, "gamma_q16": 0}, "AFSMC_ERR_PERIOD"),
    ({"thrust_limit_uN": 0}, "AFSMC_ERR_THRUST_LIMIT"), ({"thrust_limit_uN": -1}, "AFSMC_ERR_THRUST_LIMIT"),
    ({"thrust_limit_uN": 1}, "AFSMC_OK"), ({"thrust_limit_uN": I32_MAX}, "AFSMC_OK"),
    ({"smoothing": 1}, "AFSMC_ERR_SMOOTHING"), ({"smoothing": 2}, "AFSMC_ERR_SMOOTHING"),
    *[({"centres_q4": centres(**{f"c{r + 1}": PAPER.centres_q4[r]})}, "AFSMC_ERR_CENTRES")
      for r in range(6)],                                    # each adjacent pair equal
    *[({"centres_q4": centres(**{f"c{r}": PAPER.centres_q4[r + 1] + 1})}, "AFSMC_ERR_CENTRES")
      for r in range(6)],                                    # each adjacent pair reversed
    ({"centres_q4": centres(c0=-80001, c6=80001)}, "AFSMC_OK"),
    # the s range: phi and the centres in um/s Q8 must fit int32 (|.| <= 2^27 - 1 in Q4,
    # -2^27 for the lowest centre)
    ({"phi_q4": (1 << 27) - 1}, "AFSMC_OK"), ({"phi_q4": 1 << 27}, "AFSMC_ERR_RANGE"),
    ({"centres_q4": centres(c0=-(1 << 27))}, "AFSMC_OK"),
    ({"centres_q4": centres(c0=-(1 << 27) - 1)}, "AFSMC_ERR_RANGE"),
    ({"centres_q4": centres(c6=(1 << 27) - 1)}, "AFSMC_OK"),
    ({"centres_q4": centres(c6=1 << 27)}, "AFSMC_ERR_RANGE"),
])
def test_each_parameter_at_and_beyond_its_bound(changes, want):
    assert status(dataclasses.replace(PAPER, **changes)) == want


@pytest.mark.parametrize("changes,want", [
    # m^ mu = round(m^ mu_q16 / 2^16) <= INT32_MAX (m^ lambda = m^ here: lambda = 1)
    ({"mass_hat_q16": I32_MAX}, "AFSMC_OK"),
    ({"mass_hat_q16": I32_MAX, "mu_q16": 65537}, "AFSMC_ERR_RANGE"),
    # m^ lambda = round(m^ lambda_q24 / 2^24) <= INT32_MAX
    ({"mass_hat_q16": I32_MAX, "lambda_q24": (1 << 24) + 1}, "AFSMC_ERR_RANGE"),
    ({"mass_hat_q16": 1 << 24, "lambda_q24": I32_MAX}, "AFSMC_OK"),
    ({"mass_hat_q16": (1 << 24) + 1, "lambda_q24": I32_MAX}, "AFSMC_ERR_RANGE"),
    # m^ (mu - 1) lambda: 256 kg * 1 * 127.99 /s = INT32_MAX exactly; mu a little more: over
    ({"mass_hat_q16": 1 << 24, "mu_q16": 2 << 16, "lambda_q24": I32_MAX}, "AFSMC_OK"),
    ({"mass_hat_q16": 1 << 24, "mu_q16": (2 << 16) + 1, "lambda_q24": I32_MAX}, "AFSMC_ERR_RANGE"),
    # k0 = round(m^ mu eta_q4 / 16) + delta 2^16 < 2^47: 1 kg, delta = INT32_MAX uN
    ({"delta_uN": I32_MAX, "eta_q4": 15}, "AFSMC_OK"),        # 2^47 - 4096
    ({"delta_uN": I32_MAX, "eta_q4": 16}, "AFSMC_ERR_RANGE"),  # 2^47
    # gamma dt = round(gamma_q16 period 256 / 10^6) <= INT32_MAX
    ({"gamma_q16": 8397005, "period_us": 999000}, "AFSMC_OK"),          # INT32_MAX exactly
    ({"gamma_q16": 8397006, "period_us": 999000}, "AFSMC_ERR_RANGE"),
    ({"gamma_q16": 8388608, "period_us": 1_000_000}, "AFSMC_ERR_RANGE"),  # 2^31
])
def test_each_derived_constant_at_and_beyond_its_range(changes, want):
    assert status(dataclasses.replace(TINY, **changes)) == want


def test_gamma_dt_inputs_of_the_edge_cases_give_the_stated_words():
    assert rnd(1954687337 * 72000, 1 << 16) == I32_MAX     # the m-mu-at-int32-max case below
    assert rnd(8397005 * 999000 * 256, 10**6) == I32_MAX
    assert rnd(8397006 * 999000 * 256, 10**6) > I32_MAX
    assert (1 << 16) * I32_MAX + rnd((1 << 16) * 15, 16) == (1 << 47) - 4096


def ratio(d: int) -> tuple[int, int, int]:
    """(inv, sh, k) of RANGES.md for a divisor d in [2^b, 2^(b+1))."""
    b = d.bit_length() - 1
    inv = -(-(1 << (31 + b)) // d)
    return inv, 31 - b, b


@pytest.mark.parametrize("p", [
    PAPER,
    dataclasses.replace(PAPER, mass_hat_q16=3260416, mu_q16=72090, drag_bound_q36=1717987),
    dataclasses.replace(PAPER, mass_hat_q16=123457, mu_q16=200000, lambda_q24=987654321,
                        eta_q4=7777777, delta_uN=1234567, gamma_q16=5, period_us=999_999,
                        phi_q4=3, centres_q4=(-5, -3, -2, 0, 1, 40, 1 << 20),
                        thrust_limit_uN=7),
    # m^ mu = round(1954687337 * 72000 / 2^16) = INT32_MAX exactly: the last m^ mu whose
    # m^ mu eta term is computed (one more and configure refuses the range)
    dataclasses.replace(PAPER, mass_hat_q16=1954687337, mu_q16=72000, eta_q4=16),
], ids=["paper-known", "paper-uncertain", "odd", "m-mu-at-int32-max"])
def test_derived_constants_are_the_documented_formulas(p):
    c = config(p)
    m_mu = rnd(p.mass_hat_q16 * p.mu_q16, 1 << 16)
    m_mu1 = rnd(p.mass_hat_q16 * (p.mu_q16 - 65536), 1 << 16)
    k0 = rnd(m_mu * p.eta_q4, 16) + p.delta_uN * 65536
    assert (c.lambda_q24, c.one_q24, c.one_q16, c.mass_hat_q16) == (
        p.lambda_q24, 1 << 24, 1 << 16, p.mass_hat_q16)
    assert c.neg_m_lambda_q16 == -rnd(p.mass_hat_q16 * p.lambda_q24, 1 << 24)
    assert c.m_mu1_q16 == m_mu1
    assert c.neg_m_mu1_lambda_q16 == -rnd(m_mu1 * p.lambda_q24, 1 << 24)
    assert (c.drag_hat_q36, c.drag_bound_q36) == (p.drag_hat_q36, p.drag_bound_q36)
    assert c.k0r_f16 == k0 + 0x8000
    assert c.gdt_q24 == rnd(p.gamma_q16 * p.period_us * 256, 10**6)
    assert c.thrust_limit_uN == p.thrust_limit_uN
    # the limits on u + 1/2 uN (the step's sum carries the rounding half)
    assert c.thrust_hi_f30 == (p.thrust_limit_uN + 1) * (1 << 30)
    assert c.thrust_lo_f30 == -p.thrust_limit_uN * (1 << 30)
    assert c.phi_q8 == p.phi_q4 * 16
    assert (c.phi.inv, c.phi.sh, c.phi.k) == ratio(p.phi_q4 * 16)
    assert list(c.centres_q8) == [x * 16 for x in p.centres_q4]
    for r in range(6):
        d = (p.centres_q4[r + 1] - p.centres_q4[r]) * 16
        assert (c.cell[r].lo_q8, c.cell[r].width_q8) == (p.centres_q4[r] * 16, d), r
        assert (c.cell[r].inv, 31 - c.cell[r].k, c.cell[r].k) == ratio(d), r


def test_a_refused_configuration_leaves_the_config_untouched():
    so = lib.load()
    cfg = lib.Config()
    ctypes.memset(ctypes.byref(cfg), 0x5A, ctypes.sizeof(cfg))
    before = bytes(cfg)
    p = lib.Params()
    for f, _ in lib.Params._fields_:
        if f == "centres_q4":
            for i, v in enumerate(PAPER.centres_q4):
                p.centres_q4[i] = v
        else:
            setattr(p, f, getattr(PAPER, f))
    p.gamma_q16, p.period_us = 1 << 24, 1_000_000           # gamma dt = 2^32: out of range
    assert so.afsmc_configure(ctypes.byref(cfg), ctypes.byref(p)) == 15
    assert bytes(cfg) == before
    assert so.afsmc_configure(None, ctypes.byref(p)) == 1  # AFSMC_ERR_NULL
    assert so.afsmc_configure(ctypes.byref(cfg), None) == 1


def test_reset_clears_the_estimate_the_counters_and_the_step_count():
    fx = FixedController.from_raw(dataclasses.replace(PAPER, thrust_limit_uN=1))
    for _ in range(3):
        fx.step_raw(RawInput(100000, 0, 0, 0, 0))
    assert fx.steps == 3 and fx.sat_events()["thrust"] == 3 and any(fx._state.d_hat_q32)
    fx.reset()
    assert fx.steps == 0 and sum(fx.sat_events().values()) == 0
    assert list(fx._state.d_hat_q32) == [0] * 7


def drag_av(c: int, lim: int) -> int:
    """The smallest |z'| in [1, 2^31] (um/s) at which the step's drag term round(c |z'| /
    2^20) |z'| (uN Q16) reaches lim, else 2^31 + 1: the definition of afsmc_config_t's drag
    bounds (RANGES.md), by a bisection of exact integers."""
    lo, hi = 0, (1 << 31) + 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if half_up_q20(c * mid) * mid >= lim:
            hi = mid
        else:
            lo = mid
    return hi


def half_up_q20(x: int) -> int:
    return (x + (1 << 19)) >> 20


@pytest.mark.parametrize("c_hat,c_bound", [
    (PAPER.drag_hat_q36, PAPER.drag_bound_q36),
    (17179869, 1717987),
    (0, 1),                    # none up to 2^31: 2^31 + 1
    (1 << 29, I32_MAX),        # c^: exactly 2^47 at |z'| = 2^19, so z' < 0 clamps one later
    # at |z'| = 393219, c^ |z'| is 2^19 - 1 above a multiple of 2^20: the coefficient's
    # rounding is one short of its tie, and with it the product is just below 2^47 (one more
    # in the coefficient and it would not be)
    (954422613, 954422613 + 1),
    (I32_MAX, 0),
])
def test_the_drag_bounds_are_the_smallest_speeds_at_which_the_step_clamps(c_hat, c_bound):
    c = config(dataclasses.replace(PAPER, drag_hat_q36=c_hat, drag_bound_q36=c_bound))
    pos, neg, bound = drag_av(c_hat, 1 << 47), drag_av(c_hat, (1 << 47) + 1), drag_av(c_bound, 1 << 47)
    assert (c.drag_hat_pos_av_um_s, c.drag_hat_neg_av_um_s, c.drag_bound_av_um_s) == (pos, neg, bound)
    assert (c.drag_free_av_um_s, c.drag_free_neg_av_um_s) == (min(pos, bound), min(neg, bound))


def test_the_drag_bound_cases_are_what_their_comments_say():
    assert half_up_q20((1 << 29) << 19) << 19 == 1 << 47
    assert drag_av(1 << 29, 1 << 47) == 1 << 19 and drag_av(1 << 29, (1 << 47) + 1) == (1 << 19) + 1
    a = 393219
    assert (954422613 * a) % (1 << 20) == (1 << 19) - 1
    assert half_up_q20(954422613 * a) * a < 1 << 47 <= (half_up_q20(954422613 * a) + 1) * a
    assert drag_av(954422613, 1 << 47) == a + 1
    assert drag_av(0, 1) == drag_av(1, 1 << 47) == (1 << 31) + 1
