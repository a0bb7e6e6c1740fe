"""The ONE conversion from SI to the firmware's raw words, both ways.

- `to_raw_params(controller_params, control_rate_hz)`: scenario ControllerParams -> raw
  fixed-point parameters (formats in firmware/include/afsmc/afsmc.h and firmware/RANGES.md).
- `quantise_input(inp)`: a ControlInput (SI) -> the five int32 boundary words (um, um/s,
  um/s^2), round half away from zero, saturated to int32. Every transport uses this.
- `thrust_N(raw)` etc.: raw output words -> SI.

Rounding rule for both: nearest, ties away from zero (the firmware's rule too)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from afsmc.controller import ControlInput
from afsmc.errors import UserError
from afsmc.firmware.lib import NSETS, SMOOTHING_SAT

INT32_MIN = -(1 << 31)
INT32_MAX = (1 << 31) - 1

# Scale factors: raw = round(SI * scale)
UM = 1e6                      # m -> um (also m/s -> um/s, m/s^2 -> um/s^2, N -> uN)
Q4_UM = 16e6                  # m/s -> um/s Q4
MASS_Q16 = 65536.0            # kg -> kg Q16
DRAG_Q36 = 2.0**36 * 1e-6     # N s^2/m^2 -> uN s^2/um^2 Q36
MU_Q16 = 65536.0
LAMBDA_Q24 = 2.0**24          # 1/s -> 1/s Q24
GAMMA_Q16 = 65536.0           # N/(m/s)/s = uN/(um/s)/s -> Q16

DEFAULT_THRUST_LIMIT_N = 500.0   # the thruster's range; the paper's runs stay far below it


class ConversionError(UserError):
    """An SI value that has no raw representation (NaN, out of range, unsupported option)."""


def round_half_away(x: float) -> int:
    """Nearest integer, ties away from zero. NaN raises ValueError; +-inf raise OverflowError."""
    if math.isnan(x):
        raise ValueError("NaN has no integer value")
    r = math.floor(abs(x) + 0.5)
    return int(r) if x >= 0 else -int(r)


def quantise(x: float, scale: float) -> int:
    """round_half_away(x * scale), saturated to int32 (NaN raises ValueError)."""
    if math.isnan(x):
        raise ValueError("cannot quantise NaN")
    y = x * scale
    if y >= INT32_MAX:
        return INT32_MAX
    if y <= INT32_MIN:
        return INT32_MIN
    return max(INT32_MIN, min(INT32_MAX, round_half_away(y)))


@dataclass(frozen=True, slots=True)
class RawInput:
    depth_um: int
    velocity_um_s: int
    z_d_um: int
    z_d_dot_um_s: int
    z_d_ddot_um_s2: int

    def as_tuple(self) -> tuple[int, int, int, int, int]:
        return (self.depth_um, self.velocity_um_s, self.z_d_um, self.z_d_dot_um_s,
                self.z_d_ddot_um_s2)


def quantise_input(inp: ControlInput) -> RawInput:
    """SI -> int32 boundary words: um, um/s, um, um/s, um/s^2 (half away from zero, saturated)."""
    return RawInput(quantise(inp.z_m, UM), quantise(inp.z_dot_m_s, UM), quantise(inp.z_d_m, UM),
                    quantise(inp.z_d_dot_m_s, UM), quantise(inp.z_d_ddot_m_s2, UM))


def dequantise_input(raw: RawInput, t_s: float) -> ControlInput:
    """The SI values the raw words stand for exactly (used to feed the float reference the
    same state the firmware sees)."""
    return ControlInput(t_s=t_s, z_m=raw.depth_um / UM, z_dot_m_s=raw.velocity_um_s / UM,
                        z_d_m=raw.z_d_um / UM, z_d_dot_m_s=raw.z_d_dot_um_s / UM,
                        z_d_ddot_m_s2=raw.z_d_ddot_um_s2 / UM)


def _param(name: str, value: float, scale: float) -> int:
    if not math.isfinite(value):
        raise ConversionError(f"controller.{name}: {value!r} is not finite")
    y = round_half_away(value * scale)
    if not INT32_MIN <= y <= INT32_MAX:
        raise ConversionError(f"controller.{name}: {value:g} is outside the firmware format "
                              f"(raw {y} does not fit int32 with scale {scale:g})")
    return y


@dataclass(frozen=True, slots=True)
class RawParams:
    mass_hat_q16: int
    drag_hat_q36: int
    mu_q16: int
    drag_bound_q36: int
    delta_uN: int
    lambda_q24: int
    eta_q4: int
    phi_q4: int
    gamma_q16: int
    period_us: int
    centres_q4: tuple[int, ...]
    thrust_limit_uN: int
    smoothing: int


def control_period_us(control_rate_hz: float) -> int:
    period = 1e6 / control_rate_hz
    us = round_half_away(period)
    if us < 1 or us > 1_000_000:
        raise ConversionError(f"sim.control_rate_hz: {control_rate_hz:g} Hz gives a period of "
                              f"{period:g} us, outside the firmware's 1..1000000 us")
    return us


def to_raw_params(p, control_rate_hz: float, thrust_limit_N: float = DEFAULT_THRUST_LIMIT_N) -> RawParams:
    """Scenario ControllerParams (SI) -> the firmware's raw parameters. The firmware validates
    them again (afsmc_configure) and refuses bad values with its own status codes; this
    function only refuses what has no raw word at all, and tanh smoothing, which the
    firmware does not implement."""
    if p.smoothing != "sat":
        raise ConversionError(f"controller.smoothing: {p.smoothing!r} is not supported by the "
                              "fixed-point firmware, which implements only 'sat' (tanh is "
                              "float-reference only)")
    if len(p.centers) != NSETS:
        raise ConversionError(f"controller.centers: the firmware has {NSETS} sets, got {len(p.centers)}")
    return RawParams(
        mass_hat_q16=_param("mass_hat_kg", p.mass_hat_kg, MASS_Q16),
        drag_hat_q36=_param("drag_hat", p.drag_hat, DRAG_Q36),
        mu_q16=_param("mu", p.mu, MU_Q16),
        drag_bound_q36=_param("drag_bound", p.drag_bound, DRAG_Q36),
        delta_uN=_param("delta_N", p.delta_N, UM),
        lambda_q24=_param("lambda", p.lambda_, LAMBDA_Q24),
        eta_q4=_param("eta", p.eta, Q4_UM),
        phi_q4=_param("phi", p.phi, Q4_UM),
        gamma_q16=_param("gamma", p.gamma, GAMMA_Q16),
        period_us=control_period_us(control_rate_hz),
        centres_q4=tuple(_param(f"centers[{i}]", c, Q4_UM) for i, c in enumerate(p.centers)),
        thrust_limit_uN=_param("thrust_limit_N", thrust_limit_N, UM),
        smoothing=SMOOTHING_SAT,
    )


def thrust_N(raw_uN: int) -> float:
    return raw_uN / UM


def s_m_s(raw_q4: int) -> float:
    return raw_q4 / Q4_UM


def force_N(raw_uN: int) -> float:
    return raw_uN / UM


def d_hat_f16_N(raw: int) -> float:
    """A D^ accumulator (afsmc_state_t.d_hat_f16: int64 uN Q32 despite the name) in N."""
    return raw / 4294967296.0 / UM
