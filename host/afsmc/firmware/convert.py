"""The ONE conversion from SI to the firmware's raw words, both ways.

- `to_raw_params(controller_params, control_rate_hz)`: scenario ControllerParams -> raw
  fixed-point parameters, with the names, scales and SI fields of the board's parameter table
  (afsmc.params, generated from protocol/parameters.toml; formats in afsmc.h and RANGES.md).
- `quantise_input(inp)`: a ControlInput (SI) -> the five int32 boundary words (um, um/s,
  um/s^2), saturated to int32. Every transport uses this.
- `thrust_N(raw)` etc.: raw output words -> SI.

Rounding here, for both: nearest, ties away from zero, as the firmware's configure-time
arithmetic (fixed.c) and its float32 parameter conversion (f32_fixed.c). The control step
itself rounds ties towards +inf (firmware/RANGES.md); that is the firmware's business."""

from __future__ import annotations

import math
from dataclasses import dataclass

from afsmc.controller import ControlInput
from afsmc.errors import UserError
from afsmc import params
from afsmc.firmware.lib import NSETS, SMOOTHING_SAT

INT32_MIN = -(1 << 31)
INT32_MAX = (1 << 31) - 1

# Scales of the boundary words (not parameters: those are in the parameter table).
UM = 1e6                      # m -> um (also m/s -> um/s, m/s^2 -> um/s^2, N -> uN)
Q4_UM = 16e6                  # m/s -> um/s Q4 (the telemetry's s)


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


def quantise_um(x: float) -> int:
    """quantise(x, UM), written out for the per-step hot path (the same result for every x,
    NaN included: tests/test_sil_hot_path.py)."""
    y = x * UM
    if y >= INT32_MAX:
        return INT32_MAX
    if y <= INT32_MIN:
        return INT32_MIN
    if y != y:
        raise ValueError("cannot quantise NaN")
    if y >= 0:
        return math.floor(y + 0.5)
    return -math.floor(-y + 0.5)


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


def default_thrust_limit_N() -> float:
    """The core's |u| clamp by default (the parameter table's default: the thruster's range;
    the paper's runs stay far below it)."""
    info = params.by_core_field()["thrust_limit_uN"]
    return info.to_si(info.default)


def _si_value(p, field: str) -> float:
    name, i = params.split_field(field)
    v = getattr(p, name)
    return v if i is None else v[i]


def to_raw_params(p, control_rate_hz: float, thrust_limit_N: float | None = None) -> RawParams:
    """Scenario ControllerParams (SI) -> the firmware's raw parameters: every parameter of the
    table with a core field, from its SI field and scale. Three have no scenario field: the
    period (from control_rate_hz), the thrust limit (the argument, else the table's default)
    and smoothing (sat). The firmware validates the words again (afsmc_configure) and refuses
    bad values with its own status codes; this function only refuses what has no raw word at
    all, and tanh smoothing, which the firmware does not implement."""
    if p.smoothing != "sat":
        raise ConversionError(f"controller.smoothing: {p.smoothing!r} is not supported by the "
                              "fixed-point firmware, which implements only 'sat' (tanh is "
                              "float-reference only)")
    if len(p.centers) != NSETS:
        raise ConversionError(f"controller.centers: the firmware has {NSETS} sets, got {len(p.centers)}")
    if thrust_limit_N is None:
        thrust_limit_N = default_thrust_limit_N()
    words: dict[str, int] = {}
    arrays: dict[str, dict[int, int]] = {}
    for info in params.table():
        if info.core is None:
            continue
        field, i = params.split_field(info.core)
        if info.si is not None:
            raw = _param(info.si, _si_value(p, info.si), info.scale)
        elif field == "period_us":
            raw = control_period_us(control_rate_hz)
        elif field == "thrust_limit_uN":
            raw = _param("thrust_limit_N", thrust_limit_N, info.scale)
        elif field == "smoothing":
            raw = SMOOTHING_SAT
        else:
            raise ConversionError(f"{info.name}: the parameter table gives no SI field for "
                                  f"core field {info.core}")
        if i is None:
            words[field] = raw
        else:
            arrays.setdefault(field, {})[i] = raw
    for field, items in arrays.items():
        words[field] = tuple(items[k] for k in range(len(items)))  # type: ignore[assignment]
    return RawParams(**words)  # type: ignore[arg-type]


def thrust_N(raw_uN: int) -> float:
    return raw_uN / UM


def s_m_s(raw_q4: int) -> float:
    return raw_q4 / Q4_UM


def force_N(raw_uN: int) -> float:
    return raw_uN / UM


def d_hat_q32_N(raw: int) -> float:
    """A D^ accumulator (afsmc_state_t.d_hat_q32: int64 uN Q32) in N."""
    return raw / 4294967296.0 / UM


# --------------------------------------------------------------------------- sensor mode
# The board's sensor-mode words (issue 11) from the scenario's [sensor], [estimator] and
# [thruster]: the formats of firmware/sensor/ms5837.h, firmware/estimator/depth_est.h and
# firmware/thrust/thrust_map.h. Rounding: nearest, ties away from zero, as above.

G_UM_S2 = 9806650             # g = 9.80665 m/s^2, the accelerometer offset of a level board


@dataclass(frozen=True, slots=True)
class SensorModeWords:
    prom: tuple[int, ...]
    density_g_m3: int
    surface_dmbar: int
    alpha_q16: int
    beta_q16: int
    dt_us: int
    meas_period_us: int
    acc_lsb_q8: int               # the board's parameter word; the estimator's Q16 is it * 256
    acc_offset_um_s2: int
    us_fwd: tuple[int, ...]
    thrust_fwd_mN: tuple[int, ...]
    us_rev: tuple[int, ...]
    thrust_rev_mN: tuple[int, ...]
    thr_count: int
    f_min_uN: int
    health_timeout_us: int        # firmware/sensor/sensor_health.h
    health_gate_um: int
    health_stuck_n: int


def sensor_mode_words(scenario) -> SensorModeWords:
    """The raw words the board's sensor mode is configured with, from the scenario."""
    sn, est, th = scenario.sensor, scenario.estimator, scenario.thruster
    us, n = th.curve_us, th.curve_N
    rev = [i for i, w in enumerate(us) if w < 1500][::-1]     # from the dead band outwards
    fwd = [i for i, w in enumerate(us) if w > 1500]
    return SensorModeWords(
        prom=tuple(sn.prom),
        density_g_m3=round_half_away(sn.water_density_kg_m3 * 1000.0),
        surface_dmbar=round_half_away(sn.surface_pressure_mbar * 10.0),
        alpha_q16=round_half_away(est.alpha * 65536.0),
        beta_q16=round_half_away(est.beta * 65536.0),
        dt_us=round_half_away(1e6 / scenario.sim.control_rate_hz),
        meas_period_us=round_half_away(1e6 / sn.rate_hz),
        acc_lsb_q8=round_half_away(sn.accel_lsb_m_s2 * UM * 256.0),
        acc_offset_um_s2=G_UM_S2,
        us_fwd=tuple(int(us[i]) for i in fwd),
        thrust_fwd_mN=tuple(round_half_away(n[i] * 1000.0) for i in fwd),
        us_rev=tuple(int(us[i]) for i in rev),
        thrust_rev_mN=tuple(round_half_away(-n[i] * 1000.0) for i in rev),
        thr_count=th.count,
        f_min_uN=round_half_away(th.f_min_N * UM),
        health_timeout_us=round_half_away(sn.lost_timeout_s * 1e6),
        health_gate_um=round_half_away(sn.gate_m * UM),
        health_stuck_n=sn.stuck_repeats,
    )


def sensor_mode_param_values(w: SensorModeWords) -> dict[str, int]:
    """The board's parameter words of the sensor mode, by name: the table marks each with the
    SensorModeWords field that fills it (host_role "sensor_words.<field>[index]"), and the
    mode parameter (host_role "board_mode") with 1, the sensor mode."""
    from afsmc import params

    out: dict[str, int] = {params.by_host_role("board_mode").name: 1}
    for p in params.table():
        if p.host_role is not None and p.host_role.startswith("sensor_words."):
            field, index = params.split_field(p.host_role[len("sensor_words."):])
            value = getattr(w, field)
            out[p.name] = value if index is None else value[index]
    return out
