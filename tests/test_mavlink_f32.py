"""The firmware's float-free float32 <-> fixed-point conversions (firmware/mavlink/f32_fixed.c)
agree bit for bit with the host's exact reference (afsmc.transport.mavlink_dialect) over edge
values and a large random sample, for every scale the board's MAVLink adapter uses."""

from __future__ import annotations

import ctypes
import math
import os
import random
import struct
import subprocess
from pathlib import Path

import pytest

from afsmc.transport.mavlink_dialect import (
    FxScale,
    bits_f32,
    exact_f32_for_raw,
    f32_bits,
    f32_to_fixed,
    fixed_to_f32,
)

ROOT = Path(__file__).resolve().parents[1]
LIB = Path(os.environ.get("AFSMC_F32_LIB", ROOT / "build" / "host" / "libafsmc_mavlink_f32.so"))

STATUS = {0: "ok", 1: "saturated", 2: "not_finite", 3: "bad_scale"}

# the board's formats (see firmware/mavlink/mavlink_board.c) and extremes of the allowed range
SCALES = [
    FxScale(1, 1, 0),
    FxScale(1000000, 1, 0),  # N -> uN, m -> um
    FxScale(1, 1, 16),  # kg Q16, gamma Q16, mu Q16
    FxScale(1, 1, 24),  # lambda Q24
    FxScale(1000000, 1, 4),  # m/s -> um/s Q4
    FxScale(1, 1000000, 36),  # N s^2/m^2 -> uN s^2/um^2 Q36
    FxScale(1000, 1, 0),  # s -> ms
    FxScale(1, 1000000, 4),  # um/s Q4 -> m/s
    FxScale(1000000000, 1, 64),
    FxScale(1, 1000000000, -64),
    FxScale(999999937, 1000000000, -7),
]


class _Scale(ctypes.Structure):
    _fields_ = [("num", ctypes.c_uint32), ("den", ctypes.c_uint32), ("exp2", ctypes.c_int32)]


@pytest.fixture(scope="module")
def lib():
    if not LIB.exists():
        subprocess.run(["make", "-s", str(LIB.relative_to(ROOT))], cwd=ROOT, check=True)
    lib = ctypes.CDLL(str(LIB))
    lib.afsmc_f32_to_i32.argtypes = [ctypes.c_uint32, ctypes.POINTER(_Scale), ctypes.POINTER(ctypes.c_int32)]
    lib.afsmc_f32_to_i32.restype = ctypes.c_int
    lib.afsmc_i32_to_f32.argtypes = [ctypes.c_int32, ctypes.POINTER(_Scale)]
    lib.afsmc_i32_to_f32.restype = ctypes.c_uint32
    return lib


def _c_to_fixed(lib, bits: int, sc: FxScale):
    out = ctypes.c_int32(0x5A5A5A5A)
    st = lib.afsmc_f32_to_i32(bits, ctypes.byref(_Scale(sc.num, sc.den, sc.exp2)), ctypes.byref(out))
    return STATUS[st], (out.value if st in (0, 1) else None)


def _c_to_f32(lib, raw: int, sc: FxScale) -> int:
    return lib.afsmc_i32_to_f32(raw, ctypes.byref(_Scale(sc.num, sc.den, sc.exp2)))


EDGE_FLOATS = [
    0x00000000, 0x80000000, 0x00000001, 0x80000001, 0x007FFFFF, 0x00800000, 0x3F000000,  # 0.5
    0xBF000000, 0x3F800000, 0xBF800000, 0x3EFFFFFF, 0x3F000001, 0x7F7FFFFF, 0xFF7FFFFF,
    0x4F000000, 0xCF000000, 0x4EFFFFFF, 0xCEFFFFFF,  # +-2^31 and the float below
    f32_bits(0.6), f32_bits(0.1), f32_bits(0.01), f32_bits(1.1), f32_bits(250.0),
    f32_bits(49.75), f32_bits(-0.005), f32_bits(2147.483647), f32_bits(-2147.483648),
    f32_bits(0.0000005), f32_bits(-0.0000015), f32_bits(0.0000025), f32_bits(1.5), f32_bits(2.5),
    f32_bits(-2.5), f32_bits(8388607.5), f32_bits(-8388608.5),
]
NON_FINITE = [0x7F800000, 0xFF800000, 0x7FC00000, 0xFFC00000, 0x7F800001, 0x7FFFFFFF, 0xFFFFFFFF]
EDGE_RAWS = [0, 1, -1, 2, -2, 3, 7, 2**23 - 1, 2**23, 2**23 + 1, 2**24 - 1, 2**24, 2**24 + 1,
             2**24 + 3, 2**25 + 1, 2**31 - 1, -(2**31), -(2**31) + 1, 1000000, -1000000, 999999,
             17179869, 3276800, 10066330, 160000, 123456789, -987654321]


def test_edge_floats_convert_to_fixed_exactly_as_the_host_reference(lib):
    for sc in SCALES:
        for bits in EDGE_FLOATS:
            assert _c_to_fixed(lib, bits, sc) == f32_to_fixed(bits, sc), (hex(bits), sc)


def test_nan_and_infinities_are_refused_and_leave_the_output_untouched(lib):
    for sc in SCALES:
        for bits in NON_FINITE:
            assert _c_to_fixed(lib, bits, sc) == ("not_finite", None)
            out = ctypes.c_int32(1234)
            lib.afsmc_f32_to_i32(bits, ctypes.byref(_Scale(sc.num, sc.den, sc.exp2)), ctypes.byref(out))
            assert out.value == 1234


def test_out_of_range_values_saturate_to_int32_limits(lib):
    sc = FxScale(1000000, 1, 0)
    assert _c_to_fixed(lib, f32_bits(1e6), sc) == ("saturated", 2**31 - 1)
    assert _c_to_fixed(lib, f32_bits(-1e6), sc) == ("saturated", -(2**31))
    assert _c_to_fixed(lib, 0x7F7FFFFF, sc) == ("saturated", 2**31 - 1)
    # -2^31 itself is representable, +2^31 is not
    assert _c_to_fixed(lib, 0xCF000000, FxScale()) == ("ok", -(2**31))
    assert _c_to_fixed(lib, 0x4F000000, FxScale()) == ("saturated", 2**31 - 1)


def test_ties_round_away_from_zero_into_fixed_point(lib):
    sc = FxScale()
    assert _c_to_fixed(lib, f32_bits(0.5), sc) == ("ok", 1)
    assert _c_to_fixed(lib, f32_bits(-0.5), sc) == ("ok", -1)
    assert _c_to_fixed(lib, f32_bits(2.5), sc) == ("ok", 3)
    assert _c_to_fixed(lib, f32_bits(-2.5), sc) == ("ok", -3)
    assert _c_to_fixed(lib, 0x3EFFFFFF, sc) == ("ok", 0)  # just below 0.5


def test_bad_scales_are_refused(lib):
    for sc in (FxScale(0, 1, 0), FxScale(1, 0, 0), FxScale(1, 1, 65), FxScale(1, 1, -65),
               FxScale(1000000001, 1, 0)):
        assert _c_to_fixed(lib, f32_bits(1.0), sc) == ("bad_scale", None)
        assert _c_to_f32(lib, 5, sc) == 0


def test_edge_raws_convert_to_the_nearest_float_ties_to_even(lib):
    for sc in SCALES:
        for raw in EDGE_RAWS:
            assert _c_to_f32(lib, raw, sc) == fixed_to_f32(raw, sc), (raw, sc)
    # ties to even at the float32 precision limit: 2^24 + 1 lies halfway between
    assert _c_to_f32(lib, 2**24 + 1, FxScale()) == f32_bits(float(2**24))
    assert _c_to_f32(lib, 2**24 + 3, FxScale()) == f32_bits(float(2**24 + 4))


def test_fixed_to_float_agrees_with_correctly_rounded_division_for_binary_scales(lib):
    # for power-of-two scales, float64 division is exact and struct rounds once to float32
    rng = random.Random(5)
    for _ in range(3000):
        raw = rng.randint(-(2**31), 2**31 - 1)
        e = rng.randint(-64, 64)
        want = f32_bits(math.ldexp(raw, -e))
        assert _c_to_f32(lib, raw, FxScale(1, 1, e)) == want


def test_random_sample_of_floats_and_raws_matches_the_host_reference(lib):
    rng = random.Random(20260415)
    for _ in range(20000):
        sc = rng.choice(SCALES)
        # random bit patterns (every exponent) and values near the formats' useful range
        if rng.random() < 0.5:
            bits = rng.getrandbits(32)
        else:
            bits = f32_bits(rng.uniform(-3000.0, 3000.0) * 10.0 ** rng.randint(-7, 0))
        assert _c_to_fixed(lib, bits, sc) == f32_to_fixed(bits, sc), (hex(bits), sc)
        raw = rng.randint(-(2**31), 2**31 - 1) >> rng.randint(0, 31)
        assert _c_to_f32(lib, raw, sc) == fixed_to_f32(raw, sc), (raw, sc)


def test_round_trip_raw_float_raw_is_exact_below_2_pow_23(lib):
    rng = random.Random(7)
    for _ in range(5000):
        sc = rng.choice(SCALES[:8])
        raw = rng.randint(-(2**23) + 1, 2**23 - 1)
        bits = _c_to_f32(lib, raw, sc)
        assert _c_to_fixed(lib, bits, sc) == ("ok", raw)
        assert exact_f32_for_raw(raw, sc) is not None


def test_host_reference_agrees_with_numpy_float32_where_no_double_rounding_is_possible():
    np = pytest.importorskip("numpy")
    sc = FxScale(1, 1, 16)
    for raw in EDGE_RAWS:
        assert fixed_to_f32(raw, sc) == int(np.float32(raw / 65536.0).view(np.uint32))
    assert bits_f32(fixed_to_f32(3276800, sc)) == 50.0


def test_board_conversion_of_float32_agrees_with_the_projects_si_to_raw_quantisation(lib):
    # afsmc.firmware.convert.quantise is the ONE SI->raw rule (half away from zero,
    # saturating); on float32 inputs and these scales its double product is exact
    from afsmc import params
    from afsmc.firmware import convert

    table = params.by_name()
    rng = random.Random(11)
    cases = [(convert.UM, FxScale(1000000, 1, 0)), (convert.Q4_UM, FxScale(1000000, 1, 4)),
             (table["CTL_MASS_HAT"].scale, FxScale(1, 1, 16)),
             (table["CTL_LAMBDA"].scale, FxScale(1, 1, 24))]
    for _ in range(5000):
        scale, sc = rng.choice(cases)
        x = bits_f32(f32_bits(rng.uniform(-1.0, 1.0) * 10.0 ** rng.randint(-6, 4)))
        st, raw = _c_to_fixed(lib, f32_bits(x), sc)
        assert raw == convert.quantise(x, scale), (x, sc)
        if abs(x * scale) < 2**30:
            assert st == "ok"
        elif abs(x * scale) > 2**31 + 1:
            assert st == "saturated"


def test_is_finite_is_false_exactly_for_nan_and_the_infinities(lib):
    """afsmc_f32_is_finite (f32_fixed.h): exponent field all ones (0x7F8 / 0xFF8 prefixes)
    is not finite; everything else, the largest finite float and the subnormals included,
    is."""
    lib.afsmc_f32_is_finite.argtypes = [ctypes.c_uint32]
    lib.afsmc_f32_is_finite.restype = ctypes.c_int
    for bits in NON_FINITE:
        assert lib.afsmc_f32_is_finite(bits) == 0, hex(bits)
    for bits in (0x00000000, 0x80000000, 0x00000001, 0x007FFFFF, 0x00800000, 0x3F800000,
                 0x7F7FFFFF, 0xFF7FFFFF, 0x7F000000):
        assert lib.afsmc_f32_is_finite(bits) == 1, hex(bits)


def test_ties_round_away_from_zero_through_a_divided_scale(lib):
    """N s^2/m^2 -> uN s^2/um^2 Q36 is x * 2^36 / 10^6. x = 8 500 000 * 2^-36 (a float32:
    the mantissa is below 2^24) gives exactly 8.5 LSB -> 9, and -x -> -9; x = 8 750 000 *
    2^-35 gives 17.5 -> 18. One mantissa unit either side is not a tie."""
    sc = FxScale(1, 1000000, 36)
    for mant, e, want in ((8_500_000, -36, 9), (8_750_000, -35, 18),
                          (8_499_999, -36, 8), (8_500_001, -36, 9)):
        x = math.ldexp(mant, e)
        assert struct.unpack("<f", struct.pack("<f", x))[0] == x        # exactly a float32
        assert _c_to_fixed(lib, f32_bits(x), sc) == ("ok", want), (mant, e)
        assert _c_to_fixed(lib, f32_bits(-x), sc) == ("ok", -want), (mant, e)
