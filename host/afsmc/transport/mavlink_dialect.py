"""The project's MAVLink dialect (protocol/afsmc_board.xml) on the host side, and the host's
reference conversions between float32 wire fields and the board's fixed-point integers.

The dialect module is generated with pymavlink's mavgen from the same XML the firmware build
uses (plus the common.xml that the installed pymavlink ships), into build/mavlink/python/, by
the build (firmware/mavlink.mk calls generate(); regenerated when the XML or the pymavlink
version changes). The host only loads it from the build (afsmc.paths). Nothing generated is
committed."""

from __future__ import annotations

import contextlib
import hashlib
import io
import importlib.util
import os
import shutil
import struct
import sys
import tempfile
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from types import ModuleType

from afsmc import paths

DIALECT_NAME = "afsmc_board"
#: The dialect's own message IDs (documented in protocol/MAVLINK.md).
DIALECT_MESSAGE_IDS = (54100, 54101, 54102, 54103, 54104, 54110)

_loaded: ModuleType | None = None


def _pymavlink_dir() -> Path:
    import pymavlink

    return Path(pymavlink.__file__).resolve().parent


def shipped_xml_dir() -> Path:
    """Where the installed pymavlink keeps its MAVLink 2 XML definitions."""
    return _pymavlink_dir() / "dialects" / "v20"


def _fingerprint(xml: Path) -> str:
    import pymavlink.generator.mavgen as mg

    h = hashlib.sha256(xml.read_bytes())
    h.update(str(getattr(mg, "__file__", "")).encode())
    for name in ("common.xml", "standard.xml", "minimal.xml"):
        h.update((shipped_xml_dir() / name).read_bytes())
    return h.hexdigest()[:16]


def generate(xml: Path, out_dir: Path) -> Path:
    """Generate the Python module of the dialect `xml` into out_dir (if stale); its path."""
    from pymavlink.generator import mavgen

    target = out_dir / f"{DIALECT_NAME}.py"
    stamp = out_dir / f"{DIALECT_NAME}.fingerprint"
    fp = _fingerprint(xml)
    if target.exists() and stamp.exists() and stamp.read_text().strip() == fp:
        return target
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="afsmc-mavgen-") as tmp:
        tmpd = Path(tmp)
        for name in ("common.xml", "standard.xml", "minimal.xml"):
            shutil.copy(shipped_xml_dir() / name, tmpd / name)
        shutil.copy(xml, tmpd / xml.name)
        opts = mavgen.Opts(str(tmpd / "out"), wire_protocol="2.0", language="Python", validate=False)
        with contextlib.redirect_stdout(io.StringIO()):  # mavgen narrates every step
            ok = mavgen.mavgen(opts, [str(tmpd / xml.name)])
        if not ok:
            raise RuntimeError(f"mavgen failed on {xml}")
        produced = tmpd / "out.py"
        # atomic replace: concurrent generators never see a half-written module
        tmp_target = out_dir / f".{DIALECT_NAME}.{os.getpid()}.py"
        shutil.copy(produced, tmp_target)
        os.replace(tmp_target, target)
        tmp_stamp = out_dir / f".{DIALECT_NAME}.{os.getpid()}.fingerprint"
        tmp_stamp.write_text(fp + "\n")
        os.replace(tmp_stamp, stamp)
    return target


def load() -> ModuleType:
    """The generated pymavlink module of the dialect (MAVLink class, message classes)."""
    global _loaded
    if _loaded is None:
        path = paths.require(f"{paths.MAVLINK_PYTHON}/{DIALECT_NAME}.py", "mavlink-python")
        spec = importlib.util.spec_from_file_location(f"afsmc_mavlink_{DIALECT_NAME}", path)
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = mod
        spec.loader.exec_module(mod)
        _loaded = mod
    return _loaded


def enum_names(d: ModuleType, enum: str) -> dict[int, str]:
    """A dialect enum's entries, value -> name without the enum's prefix
    (AFSMC_BOARD_MODE_ARMED -> ARMED; the generated *_ENUM_END is left out)."""
    prefix = enum + "_"
    out: dict[int, str] = {}
    for value, entry in d.enums[enum].items():
        if entry.name.endswith("_ENUM_END"):
            continue
        name = entry.name[len(prefix):] if entry.name.startswith(prefix) else entry.name
        out[int(value)] = name
    return out


# ---------------------------------------------------------------------------------------
# Reference conversions (exact rational arithmetic): what the firmware's float-free
# afsmc_f32_to_i32 / afsmc_i32_to_f32 (firmware/mavlink/f32_fixed.c) must give, bit for bit.

INT32_MIN = -(2**31)
INT32_MAX = 2**31 - 1


@dataclass(frozen=True)
class FxScale:
    """raw = value * num / den * 2**exp2."""

    num: int = 1
    den: int = 1
    exp2: int = 0

    @property
    def factor(self) -> Fraction:
        return Fraction(self.num, self.den) * (Fraction(2) ** self.exp2)


def f32_bits(x: float) -> int:
    """Bit pattern of float32(x) (x rounded to float32 by struct: nearest, ties to even)."""
    return struct.unpack("<I", struct.pack("<f", x))[0]


def bits_f32(bits: int) -> float:
    return struct.unpack("<f", struct.pack("<I", bits & 0xFFFFFFFF))[0]


def f32_to_fixed(bits: int, scale: FxScale) -> tuple[str, int | None]:
    """('ok'|'saturated'|'not_finite', raw): round(value * scale), ties away from zero."""
    if (bits >> 23) & 0xFF == 0xFF:
        return "not_finite", None
    x = Fraction(bits_f32(bits)) * scale.factor
    mag = abs(x)
    q = int(mag)  # floor for a non-negative Fraction
    if mag - q >= Fraction(1, 2):
        q += 1
    v = -q if x < 0 else q
    if v > INT32_MAX:
        return "saturated", INT32_MAX
    if v < INT32_MIN:
        return "saturated", INT32_MIN
    return "ok", v


def fixed_to_f32(raw: int, scale: FxScale) -> int:
    """Bit pattern of the float32 nearest to raw / scale (ties to even)."""
    if raw == 0:
        return 0
    x = Fraction(abs(raw)) / scale.factor
    sign = 0x80000000 if raw < 0 else 0
    # exponent e with 2^23 <= x / 2^e < 2^24
    e = x.numerator.bit_length() - x.denominator.bit_length() - 24
    while x / Fraction(2) ** e >= 2**24:
        e += 1
    while x / Fraction(2) ** e < 2**23:
        e -= 1
    m = x / Fraction(2) ** e
    mant = int(m)
    frac = m - mant
    if frac > Fraction(1, 2) or (frac == Fraction(1, 2) and mant & 1):
        mant += 1
        if mant == 2**24:
            mant //= 2
            e += 1
    biased = e + 23 + 127
    if biased >= 255:
        return sign | 0x7F800000  # not reachable in the firmware's scale range
    if biased <= 0:
        raise ValueError("subnormal result outside the firmware's scale range")
    return sign | (biased << 23) | (mant & 0x7FFFFF)


def exact_f32_for_raw(raw: int, scale: FxScale) -> int | None:
    """A float32 bit pattern that the board converts back to exactly `raw`, or None.

    Used to set a parameter over PARAM_SET (float32) to the same raw word the host's
    double-precision quantisation gives, so a lockstep run over MAVLink stays bit-identical
    to the in-process run. Tries the nearest float32 and its neighbours."""
    bits = fixed_to_f32(raw, scale)
    candidates = [bits]
    if bits & 0x7FFFFFFF:
        candidates += [bits - 1, bits + 1]
    for b in candidates:
        st, v = f32_to_fixed(b, scale)
        if st == "ok" and v == raw:
            return b
    if raw == 0:
        return 0
    return None
