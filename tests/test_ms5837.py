"""The Bar30 (MS5837-30BA): the firmware's compensation (firmware/sensor/ms5837.c, through
build/host/libafsmc_io.so) and the host's sensor model (afsmc.sensors.ms5837) against the
datasheet's worked example and against each other; the model's inverse round trip; the
PROM CRC; refusals. The C unit tests (firmware/tests/test_ms5837.c) run in test_core_c.py."""

from __future__ import annotations

import random

import numpy as np
import pytest

from afsmc.firmware import io_lib
from afsmc.sensors import ms5837 as m

EXAMPLE = dict(d1=4958179, d2=6815414)


def test_firmware_reproduces_the_datasheet_worked_example():
    rc, r = io_lib.compensate(m.DEFAULT_PROM, EXAMPLE["d1"], EXAMPLE["d2"])
    assert rc == 0
    # datasheet p. 11: dT = -5962, TEMP = 1981 (19.81 C), SENS = 1145816755, P = 39998 (3999.8 mbar)
    assert (r.d_t, r.temp1_cdeg, r.sens, r.p1_dmbar) == (-5962, 1981, 1145816755, 39998)


def test_host_model_reproduces_the_datasheet_worked_example():
    assert m.compensate(m.DEFAULT_PROM, EXAMPLE["d1"], EXAMPLE["d2"]) == (1981, 39998)


def test_firmware_and_host_compensation_agree_on_random_words_and_proms():
    rng = random.Random(11)
    for _ in range(3000):
        prom = m.make_prom(tuple(rng.randrange(65536) for _ in range(6)))
        d1, d2 = rng.randrange(1, m.ADC_MAX + 1), rng.randrange(1, m.ADC_MAX + 1)
        rc, r = io_lib.compensate(prom, d1, d2)
        assert rc in (0, 5)
        assert (r.temp_cdeg, r.p_dmbar) == m.compensate(prom, d1, d2), (prom, d1, d2)


def test_firmware_crc_equals_the_polynomial_remainder_on_random_proms():
    lib = io_lib.load()
    rng = random.Random(5)
    for _ in range(2000):
        words = [rng.randrange(65536) for _ in range(7)]
        assert lib.ms5837_crc4(io_lib.prom_array(words)) == m.crc4(words)


def test_default_prom_carries_the_crc_the_board_checks():
    # the datasheet's C1..C6 with version 0x1A: CRC 9 (worked out by polynomial division)
    assert m.DEFAULT_PROM[0] == 0x9340
    assert io_lib.load().ms5837_prom_check(io_lib.prom_array(m.DEFAULT_PROM), None) == 0


@pytest.mark.parametrize("p_mbar,t_c", [(1013.25, 15.0), (1013.3, 4.0), (3999.8, 19.81),
                                        (25000.0, 30.0), (1.0, -10.0), (1520.07, -20.0)])
def test_encode_round_trips_through_the_firmware_compensation(p_mbar, t_c):
    d1, d2 = m.encode(m.DEFAULT_PROM, p_mbar, t_c)
    rc, r = io_lib.compensate(m.DEFAULT_PROM, d1, d2)
    assert (r.p_dmbar, r.temp_cdeg) == (round(p_mbar * 10), round(t_c * 100))
    # and it is the smallest such D1: one count less reads lower
    assert m.compensate(m.DEFAULT_PROM, d1 - 1, d2)[1] < r.p_dmbar


def test_encode_round_trips_on_a_dense_sweep_of_pressures():
    prom = m.DEFAULT_PROM
    _, d2 = m.encode(prom, 1013.25, 15.0)
    for p in range(10132, 10132 + 20000, 7):  # 0 .. 200 m of sea water, every 0.7 mbar
        d1, _ = m.encode_counts(prom, p, 1500)
        assert m.compensate(prom, d1, d2)[1] == p


def test_model_words_give_the_depth_back_within_the_resolution():
    model = m.Ms5837Model(noise_mbar=0.0, temperature_c=12.0)
    lib = io_lib.load()
    cfg = io_lib.DepthCfg()
    assert lib.ms5837_depth_configure(cfg, 1025000, round(model.surface_mbar * 10)) == 0
    rng = np.random.default_rng(0)
    for depth in (0.0, 0.25, 1.0, 9.999, 100.0):
        d1, d2 = model.words(0.0, depth, rng)
        rc, r = io_lib.compensate(model.prom, d1, d2)
        depth_um = lib.ms5837_depth_um(cfg, r.p_dmbar, None)
        # 0.1 mbar = 0.995 mm of sea water: the counts round the pressure, the surface too
        assert abs(depth_um * 1e-6 - depth) <= 1.0e-3, (depth, depth_um)


def test_model_noise_has_the_osr_rms():
    model = m.Ms5837Model(osr=8192, temperature_c=20.0)
    assert model.noise_rms_mbar == pytest.approx(0.2)
    assert model.conversion_s == pytest.approx(16.44e-3)
    assert m.Ms5837Model(osr=256).conversion_s == pytest.approx(0.51e-3, abs=0.02e-3)
    rng = np.random.default_rng(1)
    ps = [m.compensate(model.prom, *model.words(0.0, 5.0, rng))[1] / 10 for _ in range(400)]
    assert 0.15 < float(np.std(ps)) < 0.26


def test_bad_prom_crc_is_refused_by_model_and_firmware_naming_the_crc():
    bad = (m.DEFAULT_PROM[0] ^ 0x1000,) + m.DEFAULT_PROM[1:]
    with pytest.raises(m.PromError, match="CRC mismatch"):
        m.Ms5837Model(prom=bad)
    assert io_lib.load().ms5837_prom_check(io_lib.prom_array(bad), None) == 2  # MS5837_E_CRC
    with pytest.raises(m.PromError, match="7 words"):
        m.crc4([1, 2, 3])


def test_firmware_refuses_zero_and_wide_adc_words():
    assert io_lib.compensate(m.DEFAULT_PROM, 0, 6815414)[0] == 3
    assert io_lib.compensate(m.DEFAULT_PROM, 1 << 24, 6815414)[0] == 4


def test_encode_refuses_pressures_and_temperatures_outside_the_rating():
    with pytest.raises(ValueError, match="outside the 30BA"):
        m.encode(m.DEFAULT_PROM, 30001.0, 15.0)
    with pytest.raises(ValueError, match="-40..85"):
        m.encode(m.DEFAULT_PROM, 1000.0, 90.0)


def test_second_order_pressure_reaches_its_documented_extreme_without_overflow():
    # A finding of the sensor fuzz target (tests/fuzz/regressions/sensor/
    # second-order-pressure-beyond-2-25): the second order's P2 goes beyond the 2^25 the
    # overflow contract once claimed (PROM words 59881, D1 15329761, D2 1792: P2 -35991141).
    # Its largest magnitude over every PROM and 24-bit word is -61721105 < 2^26 (ms5837.h),
    # refused as out of range, and the firmware and the host model agree on it exactly.
    cases = [((59881,) * 7, 15329761, 1792, -189467, -35991141),
             ((0, 0, 65535, 65535, 0, 65535, 65535), m.ADC_MAX, 1, -227368, -61721105)]
    for prom, d1, d2, temp2, p2 in cases:
        rc, r = io_lib.compensate(prom, d1, d2)
        assert (rc, r.temp_cdeg, r.p_dmbar) == (5, temp2, p2)
        assert m.compensate(prom, d1, d2) == (temp2, p2)
        assert abs(r.p_dmbar) < 2 ** 26 and abs(r.p1_dmbar) < 2 ** 23
