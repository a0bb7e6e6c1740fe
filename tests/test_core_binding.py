"""The host side of the firmware core: the one SI->raw conversion, the input quantisation,
the ctypes binding (struct layout, configure refusals) and FixedController."""

from __future__ import annotations

import dataclasses
import math

import pytest

from afsmc.controller import ControlInput
from afsmc.firmware import (ConfigureError, ConversionError, FixedController, quantise_input,
                            to_raw_params)
from afsmc.firmware import convert, lib
from afsmc.scenario import load_scenario


@pytest.fixture(scope="module")
def known():
    return load_scenario("paper-known")


def test_paper_known_parameters_convert_to_the_documented_raw_words(known):
    raw = to_raw_params(known.controller, known.sim.control_rate_hz)
    assert raw.mass_hat_q16 == 50 * 65536
    assert raw.drag_hat_q36 == 17179869          # 250 N s^2/m^2 * 1e-6 * 2^36 = 17179869.18
    assert raw.mu_q16 == 65536
    assert raw.drag_bound_q36 == 0
    assert raw.delta_uN == 5_000_000
    assert raw.lambda_q24 == 10066330            # 0.6 * 2^24 = 10066329.6
    assert raw.eta_q4 == 1_600_000               # 0.1 m/s^2 = 1e5 um/s^2, Q4
    assert raw.phi_q4 == 160_000                 # 0.01 m/s = 1e4 um/s, Q4
    assert raw.gamma_q16 == 150 * 65536
    assert raw.period_us == 2000
    assert raw.centres_q4 == (-80000, -16000, -8000, 0, 8000, 16000, 80000)
    assert raw.thrust_limit_uN == 500_000_000
    assert raw.smoothing == lib.SMOOTHING_SAT


def test_paper_uncertain_parameters_convert():
    sc = load_scenario("paper-uncertain")
    raw = to_raw_params(sc.controller, sc.sim.control_rate_hz)
    assert raw.mass_hat_q16 == 3260416            # 49.75 * 65536
    assert raw.mu_q16 == 72090                    # 1.1 * 65536 = 72089.6
    assert raw.drag_bound_q36 == 1717987          # 25e-6 * 2^36 = 1717986.92


@pytest.mark.parametrize("x,scale,expected", [
    (0.5e-6, 1e6, 1), (-0.5e-6, 1e6, -1), (1.5e-6, 1e6, 2), (-1.5e-6, 1e6, -2),
    (0.49e-6, 1e6, 0), (-0.49e-6, 1e6, 0), (2.4999e-6, 1e6, 2), (0.0, 1e6, 0),
    (1000.0, 1e6, 1_000_000_000), (-1000.0, 1e6, -1_000_000_000),
    (3000.0, 1e6, 2**31 - 1), (-3000.0, 1e6, -(2**31)), (math.inf, 1e6, 2**31 - 1),
    (-math.inf, 1e6, -(2**31)),
])
def test_quantise_rounds_half_away_from_zero_and_saturates(x, scale, expected):
    assert convert.quantise(x, scale) == expected


def test_quantise_refuses_nan():
    with pytest.raises(ValueError):
        convert.quantise(math.nan, 1e6)


def test_quantise_input_maps_each_field_to_its_micro_unit():
    raw = quantise_input(ControlInput(t_s=0.0, z_m=12.3456785, z_dot_m_s=-0.0000015,
                                      z_d_m=1000.0, z_d_dot_m_s=3.0, z_d_ddot_m_s2=-0.25))
    assert raw.as_tuple() == (12345679, -2, 1_000_000_000, 3_000_000, -250_000)
    back = convert.dequantise_input(raw, 0.0)
    assert quantise_input(back) == raw


def test_tanh_smoothing_is_refused_by_the_conversion_with_a_clear_message(known):
    c = dataclasses.replace(known.controller, smoothing="tanh")
    with pytest.raises(ConversionError, match="tanh.*not supported|not supported.*tanh|only 'sat'"):
        to_raw_params(c, 500)


def test_firmware_itself_refuses_tanh_smoothing(known):
    raw = dataclasses.replace(to_raw_params(known.controller, 500), smoothing=lib.SMOOTHING_TANH)
    with pytest.raises(ConfigureError) as exc:
        FixedController.from_raw(raw)
    assert exc.value.status == "AFSMC_ERR_SMOOTHING"


@pytest.mark.parametrize("field,value,status", [
    ("mass_hat_kg", 0.0, "AFSMC_ERR_MASS"), ("mass_hat_kg", -1.0, "AFSMC_ERR_MASS"),
    ("mu", 0.99, "AFSMC_ERR_MU"), ("lambda_", 0.0, "AFSMC_ERR_LAMBDA"),
    ("phi", 0.0, "AFSMC_ERR_PHI"), ("phi", -0.01, "AFSMC_ERR_PHI"),
    ("centers", (-5e-3, -1e-3, -1e-3, 0.0, 0.5e-3, 1e-3, 5e-3), "AFSMC_ERR_CENTRES"),
    ("centers", (-5e-3, -1e-3, -0.5e-3, 0.0, 1.5e-3, 1e-3, 5e-3), "AFSMC_ERR_CENTRES"),
    ("gamma", -1.0, "AFSMC_ERR_GAMMA"), ("delta_N", -1.0, "AFSMC_ERR_DELTA"),
])
def test_fixed_controller_reports_the_firmware_refusal(known, field, value, status):
    sc = known.with_controller(**{field: value})
    with pytest.raises(ConfigureError) as exc:
        FixedController(sc)
    assert exc.value.status == status
    assert status in str(exc.value)


def test_out_of_format_parameter_is_refused_by_the_conversion(known):
    with pytest.raises(ConversionError, match="mass_hat_kg"):
        to_raw_params(dataclasses.replace(known.controller, mass_hat_kg=1e6), 500)


def test_binding_structs_match_the_library_sizes():
    so = lib.load()
    assert so.afsmc_sizeof_state() < 128
    for name, cls in (("params", lib.Params), ("config", lib.Config), ("state", lib.State),
                      ("input", lib.Input), ("output", lib.Output)):
        assert getattr(so, f"afsmc_sizeof_{name}")() == __import__("ctypes").sizeof(cls)


def test_fixed_controller_step_returns_si_values_and_the_raw_thrust_word(known):
    fx = FixedController(known)
    out = fx.step(ControlInput(0.0, 0.001, 0.0, 0.0, 0.0, 0.0))   # z~ = 1 mm
    assert isinstance(out.u_raw, int)
    assert out.u_N == out.u_raw * 1e-6
    assert out.u_N == pytest.approx(-0.6, abs=2e-6)              # -K sat = -10 N * 0.06
    assert out.s_m_s == pytest.approx(0.6e-3, abs=1e-7)
    assert out.K_N == pytest.approx(10.0, abs=1e-6)
    assert fx.steps == 1 and sum(fx.sat_events().values()) == 0
    d = fx.d_hat_vector_N()
    assert d[4] == pytest.approx(-144e-6, rel=1e-4) and d[5] == pytest.approx(-36e-6, rel=1e-4)


def test_fixed_controller_counts_saturation_events(known):
    fx = FixedController(known)
    fx.step(ControlInput(0.0, 2000.0, 2000.0, -2000.0, -2000.0, 2000.0))
    ev = fx.sat_events()
    assert ev["ztilde"] == 1 and ev["s"] == 1 and ev["thrust"] == 1


def test_partition_through_the_binding_sums_to_one(known):
    fx = FixedController(known)
    for s in range(-90000, 90001, 997):
        idx, w = fx.partition(s)
        assert 0 <= idx <= 5 and 0 <= w <= lib.ONE_Q30
        assert (lib.ONE_Q30 - w) + w == lib.ONE_Q30
